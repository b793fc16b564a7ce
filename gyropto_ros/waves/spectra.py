"""JONSWAP and Pierson–Moskowitz seas in the IEC TS 62600-2 (ed. 2, Annex C.2) form, synthesised by
random-phase superposition from a seed (pure numpy, no rclpy).

Spectrum, one-sided, in frequency f [Hz], peak frequency f_p = 1/T_p::

    S(f) = C(γ) · (5/16) H_s² T_p⁻⁴ f⁻⁵ exp(−(5/4)(T_p f)⁻⁴) · γ^{exp(−(f − f_p)² / (2 σ² f_p²))}   [m²/Hz]
    σ = 0.07 for f ≤ f_p, 0.09 for f > f_p;   C(γ) = 1 − 0.287 ln γ

γ = 1 is the Pierson–Moskowitz (Bretschneider) spectrum. C(γ) is the standard's approximate
normalisation: H_m0 = 4 √m0 of S deviates from H_s by less than 0.2 % for 1 ≤ γ ≤ 5 (measured,
docs/waves.md), so no renormalisation is applied.

Synthesis (docs/waves.md): the band [band[0] f_p, band[1] f_p] is cut into ``n_components`` equal bins
of width Δf; component k sits at a random frequency inside its bin, f_k = f_lo + (k + ½ + jitter·(u_k − ½)) Δf
with u_k ~ U(0, 1), so the frequencies are incommensurate and the record does not repeat with period
1/Δf. Its amplitude carries the bin's exact share of the variance, a_k = √(2 ∫_bin S df) (8-point
Gauss–Legendre per bin), so Σ a_k²/2 equals the band's m0 whatever the jitter. Phases φ_k ~ U[0, 2π).
Random numbers come from ``numpy.random.default_rng(seed)``: first the n jitters u_k, then the n phases.
"""

from __future__ import annotations

import math

import numpy as np

from gyropto_ros.config import ConfigError, check_range
from gyropto_ros.waves.sea import Sea

SIGMA_BELOW_PEAK = 0.07
SIGMA_ABOVE_PEAK = 0.09
DEFAULT_N_COMPONENTS = 256
DEFAULT_BAND = (0.5, 5.0)  # × f_p: below 0.5 f_p S < e⁻²⁰ S_peak; above 5 f_p lies 0.2 % of m0 (PM tail)
DEFAULT_JITTER = 0.9
_GAUSS_POINTS = 8


def jonswap_spectrum(f, hs: float, tp: float, gamma: float = 3.3):
    """S(f) [m²/Hz] of the IEC TS 62600-2 JONSWAP spectrum at frequencies f [Hz] (f ≤ 0 gives 0)."""
    _check_parameters(hs, tp, gamma)
    f = np.asarray(f, dtype=float)
    fp = 1.0 / tp
    out = np.zeros_like(f)
    pos = f > 0.0
    fpos = f[pos]
    sigma = np.where(fpos <= fp, SIGMA_BELOW_PEAK, SIGMA_ABOVE_PEAK)
    peak = gamma ** np.exp(-((fpos - fp) ** 2) / (2.0 * sigma ** 2 * fp ** 2))
    normalisation = 1.0 - 0.287 * math.log(gamma)
    out[pos] = (normalisation * (5.0 / 16.0) * hs ** 2 * tp ** -4 * fpos ** -5
                * np.exp(-1.25 * (tp * fpos) ** -4) * peak)
    return float(out) if out.ndim == 0 else out


def pierson_moskowitz_spectrum(f, hs: float, tp: float):
    """S(f) [m²/Hz] of the Pierson–Moskowitz spectrum (JONSWAP with γ = 1)."""
    return jonswap_spectrum(f, hs, tp, 1.0)


def _check_parameters(hs, tp, gamma, source="jonswap"):
    for key, value in (("hs", hs), ("tp", tp), ("gamma", gamma)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{key} = {value!r} in {source}: must be a finite number")
    check_range("hs", hs, source, gt=0.0)
    check_range("tp", tp, source, gt=0.0)
    check_range("gamma", gamma, source, ge=1.0, le=7.0)


def _bin_variances(edges: np.ndarray, hs: float, tp: float, gamma: float) -> np.ndarray:
    """∫ S df over each bin [m²] by Gauss–Legendre quadrature (the spectrum is smooth on a bin)."""
    x, w = np.polynomial.legendre.leggauss(_GAUSS_POINTS)
    lo, hi = edges[:-1, None], edges[1:, None]
    f = 0.5 * (hi - lo) * x[None, :] + 0.5 * (hi + lo)
    return (0.5 * (hi - lo)[:, 0]) * (jonswap_spectrum(f, hs, tp, gamma) @ w)


def jonswap(hs: float, tp: float, gamma: float = 3.3, seed: int | None = 0, *,
            n_components: int = DEFAULT_N_COMPONENTS, band: tuple[float, float] = DEFAULT_BAND,
            jitter: float = DEFAULT_JITTER, ramp_duration: float = 0.0, name: str = "jonswap",
            kind: str = "jonswap") -> Sea:
    """A random-phase JONSWAP sea: significant height ``hs`` H_s [m], peak period ``tp`` T_p [s],
    peak enhancement ``gamma`` γ ∈ [1, 7], ``seed`` of numpy's default_rng (None draws one and records
    it in ``describe()``), ``n_components`` bins over ``band`` (multiples of f_p), frequency ``jitter``
    ∈ [0, 1] (fraction of a bin; 0 puts every component at its bin centre), cosine ramp [s].
    ``peak_frequency`` is ω_p = 2π/T_p exactly."""
    _check_parameters(hs, tp, gamma, name)
    if isinstance(n_components, bool) or int(n_components) != n_components or n_components < 1:
        raise ConfigError(f"n_components = {n_components!r} in {name}: must be a whole number >= 1")
    n = int(n_components)
    lo, hi = (float(b) for b in band)
    if not (0.0 < lo < 1.0 < hi and math.isfinite(hi)):
        raise ConfigError(f"band = {list(band)} in {name}: must be [lo, hi] with 0 < lo < 1 < hi (× f_p)")
    check_range("jitter", float(jitter), name, ge=0.0, le=1.0)
    if seed is None:
        seed = int(np.random.SeedSequence().entropy)
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ConfigError(f"seed = {seed!r} in {name}: must be a whole number >= 0")
    seed = int(seed)

    fp = 1.0 / tp
    edges = np.linspace(lo * fp, hi * fp, n + 1)
    df = edges[1] - edges[0]
    rng = np.random.default_rng(seed)
    u = rng.random(n)
    phase = rng.uniform(0.0, 2.0 * math.pi, n)
    f = edges[:-1] + (0.5 + jitter * (u - 0.5)) * df
    amplitude = np.sqrt(2.0 * _bin_variances(edges, hs, tp, gamma))
    info = {
        "kind": kind, "hs": float(hs), "tp": float(tp), "gamma": float(gamma), "seed": seed,
        "spectrum": "IEC TS 62600-2 ed.2 Annex C.2 JONSWAP (C = 1 - 0.287 ln gamma, sigma 0.07/0.09)",
        "band_hz": [float(edges[0]), float(edges[-1])], "bin_width_hz": float(df), "jitter": float(jitter),
    }
    return Sea(omega=2.0 * math.pi * f, amplitude=amplitude, phase=phase, ramp_duration=ramp_duration,
               peak_frequency=2.0 * math.pi / tp, name=name, info=info)


def pierson_moskowitz(hs: float, tp: float, seed: int | None = 0, *, n_components: int = DEFAULT_N_COMPONENTS,
                      band: tuple[float, float] = DEFAULT_BAND, jitter: float = DEFAULT_JITTER,
                      ramp_duration: float = 0.0, name: str = "pierson_moskowitz") -> Sea:
    """A random-phase Pierson–Moskowitz sea (the JONSWAP form with γ = 1); arguments as ``jonswap``."""
    return jonswap(hs, tp, 1.0, seed, n_components=n_components, band=band, jitter=jitter,
                   ramp_duration=ramp_duration, name=name, kind="pierson_moskowitz")


def spectral_moment(f, s, order: int) -> float:
    """m_n = ∫ f^n S(f) df [m² Hz^n] by the trapezoidal rule on the grid f [Hz] (S [m²/Hz])."""
    f = np.asarray(f, dtype=float)
    return float(np.trapezoid(f ** order * np.asarray(s, dtype=float), f))
