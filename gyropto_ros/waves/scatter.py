"""A site's sea-state scatter diagram (Hs × Tz occurrence, ``config/scatter_*.yaml``) brought to the device's
scale: bin selection and merging, Froude scaling, and the JONSWAP period ratios that turn a zero-crossing
period Tz into the peak period Tp of a sea to simulate and the energy period Te of the IEC power matrix.

Froude scaling with scale λ (full-scale length / model length), the same gravity, water of density ρ:
lengths × 1/λ, times × 1/√λ, power × ρ_model/ρ_full · λ^−3.5, so a power P at model scale is
``P · λ^3.5 · ρ_full/ρ_model`` at full scale. Occurrence (a fraction of the year) is unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gyropto_ros.config import ConfigError, check_range, config_path, load_yaml
from gyropto_ros.waves.spectra import jonswap_spectrum


@dataclass(frozen=True)
class Scatter:
    """Occurrence of sea states in bins of significant height ``hs`` [m] × zero-crossing period ``tz`` [s]
    (bin centres, full scale); ``occurrence[i, j]`` for hs[i], tz[j], in any unit (``fraction()`` normalises)."""

    name: str
    source: str
    hs: np.ndarray
    tz: np.ndarray
    occurrence: np.ndarray
    hs_width: float
    tz_width: float
    reference_total: float | None = None  # the whole scatter's total, when this is a selection of it

    def __post_init__(self):
        if self.occurrence.shape != (self.hs.size, self.tz.size):
            raise ConfigError(f"scatter {self.name}: occurrence is {self.occurrence.shape}, expected "
                              f"({self.hs.size}, {self.tz.size}) rows hs × columns tz")
        if np.any(self.occurrence < 0) or not np.all(np.isfinite(self.occurrence)) or self.occurrence.sum() <= 0:
            raise ConfigError(f"scatter {self.name}: occurrences must be finite, >= 0 and not all 0")
        for key, v in (("hs", self.hs), ("tz", self.tz)):
            if np.any(np.diff(v) <= 0) or v[0] <= 0:
                raise ConfigError(f"scatter {self.name}: {key} bin centres must be positive and increasing")

    @property
    def total(self) -> float:
        return float(self.occurrence.sum())

    def select(self, hs_range: tuple[float, float], tz_range: tuple[float, float], merge: int = 1) -> "Scatter":
        """The bins whose centres lie in ``hs_range`` × ``tz_range`` [m, s], merged ``merge`` × ``merge``
        (occurrences summed, centres averaged; the selection must divide into whole blocks). Occurrences keep
        the original total as reference: ``coverage`` says how much of it the selection holds."""
        i = np.flatnonzero((self.hs >= hs_range[0]) & (self.hs <= hs_range[1]))
        j = np.flatnonzero((self.tz >= tz_range[0]) & (self.tz <= tz_range[1]))
        if i.size == 0 or j.size == 0:
            raise ConfigError(f"scatter {self.name}: no bins in hs {list(hs_range)} m × tz {list(tz_range)} s")
        if merge < 1 or i.size % merge or j.size % merge:
            raise ConfigError(f"scatter {self.name}: {i.size} × {j.size} bins do not merge in blocks of {merge}")
        occ = self.occurrence[np.ix_(i, j)]
        occ = occ.reshape(i.size // merge, merge, j.size // merge, merge).sum(axis=(1, 3))
        return Scatter(self.name, self.source, self.hs[i].reshape(-1, merge).mean(1),
                       self.tz[j].reshape(-1, merge).mean(1), occ, self.hs_width * merge, self.tz_width * merge,
                       self.reference_total or self.total)

    @property
    def coverage(self) -> float:
        """Fraction of the full scatter's occurrence held by this (selected) one."""
        return self.total / (self.reference_total or self.total)

    def fraction(self) -> np.ndarray:
        """Occurrence as a fraction of the full scatter's total (sums to ``coverage``)."""
        return self.occurrence / (self.reference_total or self.total)


def load_scatter(path: str = "scatter_north_atlantic.yaml") -> Scatter:
    p = config_path(path)
    data = load_yaml(p)
    try:
        hs = np.asarray(data["hs"], dtype=float)
        tz = np.asarray(data["tz"], dtype=float)
        occ = np.asarray(data["occurrence"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{p}: needs hs, tz (lists of numbers) and occurrence (rows of numbers): {exc}") from exc
    widths = [float(np.diff(v).min()) if v.size > 1 else 1.0 for v in (hs, tz)]
    return Scatter(str(data.get("name", p.stem)), str(data.get("source", "")), hs, tz, occ, *widths)


@dataclass(frozen=True)
class FroudeScale:
    """Froude scaling between a full-scale site and the model (module docstring)."""

    scale: float  # λ = full-scale length / model length
    model_density: float = 1000.0  # [kg/m³]
    full_density: float = 1025.0  # [kg/m³]

    def __post_init__(self):
        check_range("froude_scale", self.scale, "sweep", gt=0.0)

    @property
    def length(self) -> float:
        return 1.0 / self.scale

    @property
    def time(self) -> float:
        return 1.0 / math.sqrt(self.scale)

    @property
    def power_to_full(self) -> float:
        """Full-scale power per model-scale watt: λ^3.5 ρ_full/ρ_model."""
        return self.scale ** 3.5 * self.full_density / self.model_density


@lru_cache(maxsize=16)
def jonswap_period_ratios(gamma: float) -> dict[str, float]:
    """Tp/Tz and Te/Tz of the project's JONSWAP spectrum (``waves.jonswap_spectrum``) with peak enhancement
    ``gamma``, from its moments on [0.2, 12] f_p: Tz = √(m0/m2), Te = m−1/m0 (the energy period)."""
    f = np.linspace(0.2, 12.0, 60001)  # tp = 1 s
    s = jonswap_spectrum(f, 1.0, 1.0, gamma)
    m0, m2, mm1 = (float(np.trapezoid(f ** k * s, f)) for k in (0, 2, -1))
    tz = math.sqrt(m0 / m2)
    return {"tp_over_tz": 1.0 / tz, "te_over_tz": (mm1 / m0) / tz}

