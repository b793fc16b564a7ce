"""Run metrics shared by the batch model, the controller evaluation, the main job and ``gyropto analyze``.

Synchronisation (the definition used everywhere in this project): the device is *in sync* at time t when
the trailing running mean of the ring speed |ψ̇| over ``window`` seconds (default 10 s) lies within
``± tolerance`` (default 25 %) of the target frequency ω0 (the wave frequency, or the peak frequency of
an irregular sea). Sync is *lost* at the first time, after having been in sync, that this fails.
The ring may turn either way (the sense follows the float's orbit), so the mean is taken of |ψ̇|'s
signed mean: |mean(ψ̇)|.
"""

from __future__ import annotations

import numpy as np

SYNC_WINDOW = 10.0  # s
SYNC_TOLERANCE = 0.25  # fraction of ω0


def trailing_mean(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """Mean of ``x`` over ``(t - window, t]`` for each sample (shorter at the start), any sample spacing."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError("t and x must be 1-D arrays of one length")
    if t.size == 0:
        return x.copy()
    # trapezoid cumulative integral, so irregular sampling is weighted by time
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ValueError("t must be strictly increasing")
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * dt)))
    start = np.searchsorted(t, t - window, side="left")
    span = t - t[start]
    out = np.where(span > 0, (cum - cum[start]) / np.where(span > 0, span, 1.0), x)
    return out


def sync_mask(t, ring_speed, omega0: float, window: float = SYNC_WINDOW,
              tolerance: float = SYNC_TOLERANCE) -> np.ndarray:
    """True where the device is in sync (module docstring). Samples before one full window are judged
    on the data so far."""
    if not omega0 > 0:
        raise ValueError(f"omega0 = {omega0}: must be > 0")
    mean = np.abs(trailing_mean(t, ring_speed, window))
    return np.abs(mean - omega0) <= tolerance * omega0


def loss_of_sync_time(t, ring_speed, omega0: float, window: float = SYNC_WINDOW,
                      tolerance: float = SYNC_TOLERANCE) -> float | None:
    """First time, after the device had been in sync, that it is out of sync; None if never lost
    (or never gained)."""
    t = np.asarray(t, dtype=float)
    mask = sync_mask(t, ring_speed, omega0, window, tolerance)
    gained = np.flatnonzero(mask)
    if gained.size == 0:
        return None
    lost = np.flatnonzero(~mask[gained[0]:])
    return None if lost.size == 0 else float(t[gained[0] + lost[0]])


def sync_retention(t, ring_speed, omega0: float, window: float = SYNC_WINDOW,
                   tolerance: float = SYNC_TOLERANCE, after: float = 0.0) -> float:
    """Fraction of time (from ``after`` on) in sync, time-weighted."""
    t = np.asarray(t, dtype=float)
    mask = sync_mask(t, ring_speed, omega0, window, tolerance)
    keep = t >= after
    if keep.sum() < 2:
        return float("nan")
    tk, mk = t[keep], mask[keep].astype(float)
    return float(np.sum(0.5 * (mk[1:] + mk[:-1]) * np.diff(tk)) / (tk[-1] - tk[0]))


def coefficient_of_variation(x) -> float:
    """std/|mean| of ``x`` (power smoothness); NaN when the mean is zero."""
    x = np.asarray(x, dtype=float)
    m = np.mean(x)
    return float(np.std(x) / abs(m)) if m != 0 else float("nan")


def lock_utilisation(t, pitch, yaw, ring, ring_speed, window: float = 4.0, detrend: float = 10.0) -> np.ndarray:
    """The share of the ring's gyroscopic drive capacity in use, ``U`` ∈ [−1, 1], per sample, from measured
    angles only: the float's pitch and yaw [rad] (their trailing means over ``detrend`` s removed), the ring
    angle ψ [rad] and the sign of the ring speed [rad/s].

    The drive torque on the ring is ``G v`` with ``v = φ̇1 cos ψ − φ̇3 sin ψ`` (docs/model.md §5): with the
    float's motion demodulated by the ring, ``z = (φ1 + i φ3) e^{iψ}``, averaged over ``window`` s to its
    co-rotating part ``z̄``, the mean drive is ``|G| ψ̇ |z̄| U`` with ``U = sign(ψ̇) Im z̄ / |z̄|``: the sine of
    the lock's phase. A lock holds where the load needs U < 1; U near 1 is the fold of the averaged ring
    equation, beyond which the lock breaks. NaN where ``z̄`` is 0."""
    t = np.asarray(t, dtype=float)
    p1 = np.asarray(pitch, dtype=float) - trailing_mean(t, pitch, detrend)
    p3 = np.asarray(yaw, dtype=float) - trailing_mean(t, yaw, detrend)
    z = (p1 + 1j * p3) * np.exp(1j * np.asarray(ring, dtype=float))
    re, im = trailing_mean(t, z.real, window), trailing_mean(t, z.imag, window)
    sense = np.sign(trailing_mean(t, ring_speed, window))
    size = np.hypot(re, im)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(size > 0, sense * im / size, np.nan)
