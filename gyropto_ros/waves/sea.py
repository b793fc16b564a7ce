"""A sea state as a finite sum of harmonic components (pure numpy, no rclpy).

Conventions, written once for the project (docs/architecture.md, "Core APIs"):

- Free-surface elevation at the float reference point, positive up [m]::

      η(t) = r(t) Σ_k a_k cos(ω_k t + φ_k)

  with angular frequencies ω_k > 0 [rad/s], amplitudes a_k ≥ 0 [m], phases φ_k [rad] and a start-up
  ramp r(t) [-].
- Complex amplitudes in capytaine's e^{−iωt} convention: η̂_k = a_k e^{−iφ_k}, so that
  η(t) = r(t) Re Σ_k η̂_k e^{−iω_k t}. An excitation transfer X(ω) [N m/m] then gives
  M(t) = r(t) Re Σ_k X(ω_k) η̂_k e^{−iω_k t}.
- Ramp: r(t) = ½(1 − cos(π t / T_r)) for 0 ≤ t < T_r, 1 for t ≥ T_r and 0 for t < 0, where T_r is
  ``ramp_duration`` [s]. With T_r = 0 there is no ramp at all: r ≡ 1, also for t < 0.

The same ``Sea`` serves the batch model (``omega``, ``complex_amplitudes()``) and the wave node
(``elevation(stamps)``), so a ROS run and a batch run of one preset and seed see the same water.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from gyropto_ros.config import ConfigError

# Components × times evaluated per block in elevation(): bounds the temporary array (~8 MB).
_BLOCK_ELEMENTS = 1_000_000


def _frozen_array(values, name: str) -> np.ndarray:
    a = np.array(values, dtype=float, ndmin=1)
    if a.ndim != 1:
        raise ConfigError(f"Sea.{name} must be one-dimensional, not of shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"Sea.{name} must be finite: {a[~np.isfinite(a)][:3].tolist()} ...")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Sea:
    """A sea state: harmonic components plus an optional start-up ramp.

    omega [rad/s] (> 0), amplitude [m] (≥ 0), phase [rad]: equal-length arrays, read-only.
    ramp_duration [s] (≥ 0): cosine ramp 0 → 1 over the first ``ramp_duration`` seconds.
    peak_frequency [rad/s]: ω0 = 2π/Tp of a spectrum, or the largest component's frequency.
    name: the preset or a short label. info: JSON-able provenance (kind, Hs, Tp, γ, seed, grid ...),
    reported by ``describe()``; not compared.
    """

    omega: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    ramp_duration: float = 0.0
    peak_frequency: float | None = None
    name: str = ""
    info: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self):
        omega = _frozen_array(self.omega, "omega")
        amplitude = _frozen_array(self.amplitude, "amplitude")
        phase = _frozen_array(self.phase, "phase")
        if not (omega.size == amplitude.size == phase.size):
            raise ConfigError(
                f"Sea {self.name!r}: omega, amplitude and phase must have equal lengths, "
                f"not {omega.size}, {amplitude.size}, {phase.size}")
        if omega.size == 0:
            raise ConfigError(f"Sea {self.name!r}: needs at least one component")
        if np.any(omega <= 0.0):
            raise ConfigError(f"Sea {self.name!r}: omega must be > 0 rad/s, got min {omega.min()}")
        if np.any(amplitude < 0.0):
            raise ConfigError(f"Sea {self.name!r}: amplitude must be >= 0 m, got min {amplitude.min()}")
        ramp = float(self.ramp_duration)
        if not (math.isfinite(ramp) and ramp >= 0.0):
            raise ConfigError(f"Sea {self.name!r}: ramp_duration = {self.ramp_duration}: must be >= 0 s")
        peak = self.peak_frequency
        if peak is None:
            peak = float(omega[int(np.argmax(amplitude))])
        peak = float(peak)
        if not (math.isfinite(peak) and peak > 0.0):
            raise ConfigError(f"Sea {self.name!r}: peak_frequency = {self.peak_frequency}: must be > 0 rad/s")
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "amplitude", amplitude)
        object.__setattr__(self, "phase", phase)
        object.__setattr__(self, "ramp_duration", ramp)
        object.__setattr__(self, "peak_frequency", peak)
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "info", dict(self.info))

    @property
    def n_components(self) -> int:
        return int(self.omega.size)

    @property
    def peak_period(self) -> float:
        """Tp = 2π/ω0 [s]."""
        return 2.0 * math.pi / self.peak_frequency

    def ramp(self, t):
        """r(t) [-] at times t [s] (scalar or array; same shape back)."""
        t_arr = np.asarray(t, dtype=float)
        if self.ramp_duration == 0.0:
            r = np.ones_like(t_arr)
        else:
            x = np.clip(t_arr / self.ramp_duration, 0.0, 1.0)
            r = 0.5 * (1.0 - np.cos(np.pi * x))
        return float(r) if r.ndim == 0 else r

    def elevation_unramped(self, t):
        """Σ a_k cos(ω_k t + φ_k) [m] at times t [s], without the ramp (scalar or array)."""
        t_arr = np.asarray(t, dtype=float)
        flat = t_arr.reshape(-1)
        out = np.empty(flat.size)
        block = max(1, _BLOCK_ELEMENTS // self.n_components)
        for start in range(0, flat.size, block):
            tt = flat[start:start + block]
            out[start:start + block] = np.cos(np.outer(tt, self.omega) + self.phase) @ self.amplitude
        out = out.reshape(t_arr.shape)
        return float(out) if out.ndim == 0 else out

    def elevation(self, t):
        """η(t) = r(t) Σ a_k cos(ω_k t + φ_k) [m] at times t [s] (scalar or array; same shape back)."""
        eta = np.asarray(self.elevation_unramped(t)) * np.asarray(self.ramp(t))
        return float(eta) if eta.ndim == 0 else eta

    def complex_amplitudes(self) -> np.ndarray:
        """η̂_k = a_k e^{−iφ_k} [m] (capytaine e^{−iωt} convention: η = r Re Σ η̂_k e^{−iω_k t})."""
        return self.amplitude * np.exp(-1j * self.phase)

    def variance(self) -> float:
        """m0 of the component sum, Σ a_k²/2 [m²] (ramp ignored)."""
        return float(0.5 * np.sum(self.amplitude ** 2))

    def significant_height(self) -> float:
        """Hm0 = 4 √m0 [m] of the components."""
        return 4.0 * math.sqrt(self.variance())

    def describe(self) -> dict:
        """A JSON-able description: name, provenance (``info``), ramp, ω0 and every component."""
        return {
            "name": self.name,
            **{k: v for k, v in self.info.items()},
            "ramp_duration": self.ramp_duration,
            "peak_frequency": self.peak_frequency,
            "peak_period": self.peak_period,
            "hm0_components": self.significant_height(),
            "n_components": self.n_components,
            "convention": "eta(t) = r(t) sum a_k cos(omega_k t + phase_k); eta_hat_k = a_k exp(-i phase_k)",
            "units": {"omega": "rad/s", "amplitude": "m", "phase": "rad", "time": "s"},
            "omega": self.omega.tolist(),
            "amplitude": self.amplitude.tolist(),
            "phase": self.phase.tolist(),
        }


def regular(period: float | None = None, amplitude: float | None = None, phase: float = 0.0, *,
            omega: float | None = None, ramp_duration: float = 0.0, name: str = "regular") -> Sea:
    """A regular wave η = a cos(ω t + φ): give ``period`` T [s] or ``omega`` ω = 2π/T [rad/s],
    ``amplitude`` a [m] (half the wave height), ``phase`` φ [rad]."""
    if (period is None) == (omega is None):
        raise ConfigError("regular(): give exactly one of period [s] or omega [rad/s]")
    if amplitude is None:
        raise ConfigError("regular(): amplitude [m] is required")
    if period is not None:
        if not (math.isfinite(period) and period > 0.0):
            raise ConfigError(f"regular(): period = {period}: must be > 0 s")
        omega = 2.0 * math.pi / period
    return Sea(omega=[omega], amplitude=[amplitude], phase=[phase], ramp_duration=ramp_duration,
               peak_frequency=omega, name=name, info={"kind": "regular"})


def harmonics(components: Iterable[tuple[float, float, float]], *, ramp_duration: float = 0.0,
              peak_frequency: float | None = None, name: str = "harmonics") -> Sea:
    """A sum of harmonic components, each (omega [rad/s], amplitude [m], phase [rad])."""
    rows = [tuple(c) for c in components]
    for i, row in enumerate(rows):
        if len(row) != 3:
            raise ConfigError(f"harmonics(): component {i} = {row!r}: must be (omega, amplitude, phase)")
    if not rows:
        raise ConfigError("harmonics(): needs at least one component")
    omega, amplitude, phase = (list(col) for col in zip(*rows, strict=True))
    return Sea(omega=omega, amplitude=amplitude, phase=phase, ramp_duration=ramp_duration,
               peak_frequency=peak_frequency, name=name, info={"kind": "harmonics"})
