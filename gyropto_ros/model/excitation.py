"""Wave-excitation moments on the float, M1 (float_pitch) and M3 (float_yaw) [N m], in lever coordinates.

Conventions (written once, shared with ``model/hydro.py`` and ``waves/sea.py``): capytaine's e^{−iωt}.
A sea η(t) = r(t) Re Σ_k η̂_k e^{−iω_k t} with η̂_k = a_k e^{−iφ_k} [m] gives

    M(t) = r(t) Re Σ_k X(ω_k) η̂_k e^{−iω_k t}          (SpectralExcitation, the reference)

with X = (X_pitch, X_yaw) [N m/m] from ``Hydrodynamics.excitation_transfer``. From elevation samples
η_n = η(n Δt) alone (the simulator node's view) the same moments are the convolution

    M(t) = ∫ K_exc(τ) η(t − τ) dτ,   K_exc(τ) = (1/π) ∫_0^∞ Re[X(ω) e^{−iωτ}] dω,

non-causal (τ < 0 reads the future: the wave stream's preview), truncated to τ ∈ [−preview, history] and
discretised as M_n = Σ_j w_j η_{n−j} with taps w_j = Δt K_exc(jΔt) (ElevationExcitation). Because X is 0
above the taper end ω_end (≤ 20 rad/s) and ω_end < π/Δt (checked), the rectangle rule is exact for
band-limited η; the only errors are the window truncation and the quadrature of K_exc (docs/model_hydro.md
gives the measured errors). All three sources share ``moments(t) -> (M1, M3)``.
"""

from __future__ import annotations

import math

import numpy as np

from gyropto_ros.config import ConfigError

# times per block in the general (non-uniform) harmonic sum: bounds temporaries to ~ block × components
_BLOCK_TIMES = 2048
# block length of the uniform-grid fast path: t = T_b + τ_i, e^{−iωt} = e^{−iωT_b} e^{−iωτ_i}
_UNIFORM_BLOCK = 512
_UNIFORM_BLOCKS_PER_PASS = 256
# a time grid counts as uniform when it lies within this of t0 + n h [s] (phase error ≤ ω·1e-9 rad)
_UNIFORM_TOLERANCE = 1e-9


def _as_times(t):
    arr = np.asarray(t, dtype=float)
    return arr, arr.reshape(-1)


def _shape_back(values: np.ndarray, shape):
    out = values.reshape(shape)
    return float(out) if out.ndim == 0 else out


def harmonic_sum(t: np.ndarray, omega: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """Re Σ_k Z[m, k] e^{−iω_k t} for 1-D times ``t`` [s]: shape (len(Z), len(t)).

    ``coefficients`` Z: complex (n_signals, n_components). On a uniform grid (the batch model's case)
    the sum is a complex matrix product of block phasors e^{−iωT_b} and in-block phasors e^{−iωτ_i},
    (n/B + B)·K exponentials instead of n·K; otherwise it is evaluated directly in blocks of times.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    z = np.atleast_2d(np.asarray(coefficients, dtype=complex))
    omega = np.asarray(omega, dtype=float).reshape(-1)
    n = t.size
    out = np.empty((z.shape[0], n))
    if n >= 4 * _UNIFORM_BLOCK:
        h = (t[-1] - t[0]) / (n - 1)
        if h > 0 and np.max(np.abs(t - (t[0] + h * np.arange(n)))) <= _UNIFORM_TOLERANCE:
            return _uniform_sum(t[0], h, n, omega, z)
    zr, zi = z.real.T, z.imag.T  # Re[Z e^{−iθ}] = Re Z cos θ + Im Z sin θ
    for start in range(0, n, _BLOCK_TIMES):
        theta = np.outer(t[start:start + _BLOCK_TIMES], omega)
        out[:, start:start + _BLOCK_TIMES] = (np.cos(theta) @ zr + np.sin(theta) @ zi).T
    return out


def _uniform_sum(t0: float, h: float, n: int, omega: np.ndarray, z: np.ndarray) -> np.ndarray:
    # Re[(W_b) (E_i)] with W = Z e^{−iωT_b}, E = e^{−iωτ_i}: only the real part is needed, so one real
    # product [Re W, −Im W] · [Re E, Im E]ᵀ (half the work of a complex one)
    m = _UNIFORM_BLOCK
    n_blocks = -(-n // m)
    theta = np.outer(np.arange(m) * h, omega)
    inner = np.hstack([np.cos(theta), -np.sin(theta)]).T  # (2K, m): [Re E, Im E]ᵀ
    n_sig = z.shape[0]
    out = np.empty((n_sig, n_blocks * m))
    for b0 in range(0, n_blocks, _UNIFORM_BLOCKS_PER_PASS):
        b1 = min(n_blocks, b0 + _UNIFORM_BLOCKS_PER_PASS)
        starts = t0 + np.arange(b0, b1) * (m * h)
        w = np.exp(-1j * np.outer(starts, omega))[None, :, :] * z[:, None, :]  # (n_sig, nb, K)
        lhs = np.concatenate([w.real, -w.imag], axis=2).reshape(n_sig * (b1 - b0), -1)
        block = (lhs @ inner).reshape(n_sig, (b1 - b0) * m)
        out[:, b0 * m:b1 * m] = block
    return out[:, :n]


class SpectralExcitation:
    """Frequency-domain reference: M(t) = r(t) Re Σ X(ω_k) η̂_k e^{−iω_k t} [N m] (module docstring).

    ``hydro``: a ``Hydrodynamics`` (``excitation_transfer``); ``sea``: a ``waves.Sea`` (``omega``,
    ``complex_amplitudes()``, ``ramp(t)``). ``coefficients`` (2, K) complex [N m] are X·η̂ per component.
    Cost: uniform time grids (e.g. the integrator's stage times) take a blocked matrix product, about
    0.1 s per 10⁶ times × 256 components on one core; arbitrary times ~10× more.
    """

    def __init__(self, hydro, sea):
        self.sea = sea
        self.omega = np.asarray(sea.omega, dtype=float)
        x_pitch, x_yaw = hydro.excitation_transfer(self.omega)
        eta_hat = np.asarray(sea.complex_amplitudes())
        self.coefficients = np.vstack([x_pitch * eta_hat, x_yaw * eta_hat])

    def moments(self, t):
        """(M1, M3) [N m] at times ``t`` [s] (scalar or array; same shape back), ramp applied."""
        arr, flat = _as_times(t)
        m = harmonic_sum(flat, self.omega, self.coefficients)
        r = np.asarray(self.sea.ramp(flat), dtype=float).reshape(-1)
        return _shape_back(m[0] * r, arr.shape), _shape_back(m[1] * r, arr.shape)

    def tabulate(self, t_start: float, t_end: float, sample_period: float = 0.01,
                 method: str = "cubic") -> "TabulatedExcitation":
        """These moments sampled every ``sample_period`` [s] on [t_start, t_end] (end included, the grid
        extended to cover it) as a TabulatedExcitation: the cheap way to feed an integrator many stage
        times (cubic at 100 Hz: 2e-6 of the RMS on the lab JONSWAP, docs/model_hydro.md)."""
        n = int(math.ceil((t_end - t_start) / sample_period - 1e-9)) + 1
        t = t_start + sample_period * np.arange(max(n, 2))
        m1, m3 = self.moments(t)
        return TabulatedExcitation(t, m1, m3, method=method)


def hermite_slopes(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Slopes [per s] of the rows of ``values`` (n_signals, n ≥ 3) at the increasing times ``t``: second-order
    finite differences, one-sided at the ends (``np.gradient(values, t, axis=1, edge_order=2)``; on a
    uniform grid the interior ones are central differences)."""
    h = np.diff(t)
    a, b = h[:-1], h[1:]  # the step before and after each interior point
    y = values
    out = np.empty_like(y)
    out[:, 1:-1] = (a * a * y[:, 2:] - b * b * y[:, :-2] + (b * b - a * a) * y[:, 1:-1]) / (a * b * (a + b))
    a, b = h[0], h[1]
    out[:, 0] = (-(2 * a + b) * b * y[:, 0] + (a + b) ** 2 * y[:, 1] - a * a * y[:, 2]) / (a * b * (a + b))
    a, b = h[-2], h[-1]
    out[:, -1] = (b * b * y[:, -3] - (a + b) ** 2 * y[:, -2] + (2 * b + a) * a * y[:, -1]) / (a * b * (a + b))
    return out


class Hermite:
    """Piecewise cubic Hermite interpolation: the rows of ``values`` (n_signals, n ≥ 2) with ``slopes``
    [per s] at the increasing ``nodes`` [s]. The one cubic rule of the project: batch tables and the
    simulator's η stream both use it. Each interval is kept as its cubic in ``t − nodes[i]`` (Horner)."""

    __slots__ = ("nodes", "coefficients")

    def __init__(self, nodes: np.ndarray, values: np.ndarray, slopes: np.ndarray):
        h = np.diff(nodes)
        y0, y1 = values[:, :-1], values[:, 1:]
        s0, s1 = slopes[:, :-1], slopes[:, 1:]
        dy = (y1 - y0) / h
        c2 = (3 * dy - 2 * s0 - s1) / h
        c3 = (s0 + s1 - 2 * dy) / (h * h)
        self.nodes = nodes
        self.coefficients = np.vstack((c3, c2, s0, y0))  # (4 · n_signals, n − 1)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Values (n_signals, len(t)) at the 1-D times ``t`` inside ``[nodes[0], nodes[-1]]``."""
        nodes = self.nodes
        i = np.minimum(np.maximum(np.searchsorted(nodes, t, side="right") - 1, 0), nodes.size - 2)
        x = t - nodes.take(i)
        c = self.coefficients.take(i, axis=1)
        k = c.shape[0] // 4
        return ((c[:k] * x + c[k:2 * k]) * x + c[2 * k:3 * k]) * x + c[3 * k:]


class TabulatedExcitation:
    """Moments from a table: ``t`` [s] strictly increasing, ``m1``, ``m3`` [N m] at those times.

    ``method`` "cubic" (default): piecewise cubic Hermite with slopes from second-order finite differences
    (``np.gradient``, edge order 2), local (an interval depends on 4 samples). Measured error on a
    sinusoid of frequency ω sampled every h: max 0.016 (ωh)³ of its amplitude (1.3e-4 at ωh = 0.2,
    i.e. 10 rad/s at 50 Hz); "linear": max (ωh)²/8 (5e-3 there). docs/model_hydro.md.
    ``moments(t)`` outside [t[0], t[-1]] (beyond 1e-9 s) raises ValueError.
    """

    METHODS = ("cubic", "linear")

    def __init__(self, t, m1, m3, method: str = "cubic"):
        t = np.array(t, dtype=float).reshape(-1)
        m = np.vstack([np.asarray(m1, dtype=float).reshape(-1), np.asarray(m3, dtype=float).reshape(-1)])
        if m.shape[1] != t.size or t.size < 2:
            raise ValueError(f"TabulatedExcitation: t, m1, m3 must have one length >= 2 "
                             f"(got {t.size}, {m.shape[1]})")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(m))):
            raise ValueError("TabulatedExcitation: t, m1, m3 must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError("TabulatedExcitation: t must be strictly increasing")
        if method not in self.METHODS:
            raise ValueError(f"TabulatedExcitation: method = {method!r}: must be one of {', '.join(self.METHODS)}")
        if method == "cubic" and t.size < 3:
            method = "linear"
        self.t, self.m, self.method = t, m, method
        self.t.setflags(write=False)
        self.m.setflags(write=False)
        self._cubic = Hermite(t, m, hermite_slopes(t, m)) if method == "cubic" else None

    @classmethod
    def on_grid(cls, t0: float, dt: float, m1, m3) -> "TabulatedExcitation":
        """The cubic table of moments at the uniform grid ``t0 + k dt`` (k = 0 … n − 1, n ≥ 3) whose end
        points only give their neighbours' slopes (central differences, as the general rule has them on a
        uniform grid): it covers ``[t0 + dt, t0 + (n − 2) dt]``. For finite moments computed on the grid (the
        simulator's η stream); not checked."""
        m = np.vstack((m1, m3))
        self = object.__new__(cls)
        self.t = t0 + dt * np.arange(1, m.shape[1] - 1)
        self.m = m[:, 1:-1]
        self.method = "cubic"
        self._cubic = Hermite(self.t, self.m, (m[:, 2:] - m[:, :-2]) / (2 * dt))
        return self

    @property
    def t_start(self) -> float:
        return float(self.t[0])

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def moments(self, t):
        """(M1, M3) [N m] at times ``t`` [s] inside the table (scalar or array; same shape back)."""
        arr, flat = _as_times(t)
        if flat.size:
            lo, hi = flat.min(), flat.max()
            t0, t1 = self.t[0], self.t[-1]
            if lo < t0 - 1e-9 or hi > t1 + 1e-9:
                raise ValueError(f"TabulatedExcitation: times [{lo}, {hi}] s outside the table [{t0}, {t1}] s")
            if lo < t0 or hi > t1:
                flat = np.minimum(np.maximum(flat, t0), t1)
        if self.method == "cubic":
            v = self._cubic(flat)
        else:
            v = np.vstack([np.interp(flat, self.t, self.m[0]), np.interp(flat, self.t, self.m[1])])
        return _shape_back(v[0], arr.shape), _shape_back(v[1], arr.shape)


class ElevationExcitation:
    """Moments from η samples at stamps n·``sample_period`` by the excitation impulse response.

    ``hydro``: a ``Hydrodynamics``; ``sample_period`` Δt [s] (the wave node's, default 0.02 s = 50 Hz);
    ``preview``, ``history`` [s] (default: ``hydro.excitation_preview``/``excitation_history``, from
    config/hydro.yaml) are rounded up to whole samples and exposed as the exact windows used:
    the moment at sample n needs samples n − ``n_history`` … n + ``n_preview``.

    - ``taps`` (2, L): weights of the window η_{n−n_history} … η_{n+n_preview} (time order), L =
      n_history + n_preview + 1; tap i is Δt·K_exc((n_history − i)Δt).
    - ``moments_at(buffer, buffer_start, start, stop)``: moments at samples start … stop−1 from a buffer
      whose first element is sample ``buffer_start`` (the node's incremental use).
    - ``table(stamps, eta)``: a ``TabulatedExcitation`` over every sample whose window is complete.
    Both go through one kernel that adds the taps one by one in a fixed order, element by element, so
    the same samples give bit-identical moments whole-record or in pieces of any size.
    """

    def __init__(self, hydro, sample_period: float = 0.02, preview: float | None = None,
                 history: float | None = None):
        dt = float(sample_period)
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"sample_period = {sample_period}: must be > 0 s")
        w_end = float(hydro.excitation_taper[1])
        if w_end >= math.pi / dt:
            raise ConfigError(f"sample_period = {dt} s: its Nyquist frequency {math.pi / dt:.3g} rad/s must be "
                              f"above the excitation band's end {w_end} rad/s (else X aliases)")
        preview = float(hydro.excitation_preview if preview is None else preview)
        history = float(hydro.excitation_history if history is None else history)
        for name, value in (("preview", preview), ("history", history)):
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} = {value}: must be >= 0 s")
        self.sample_period = dt
        self.n_preview = int(math.ceil(preview / dt - 1e-9))
        self.n_history = int(math.ceil(history / dt - 1e-9))
        tau = (self.n_history - np.arange(self.n_history + self.n_preview + 1)) * dt
        self.taps = dt * excitation_impulse_response(hydro, tau)
        self.taps.setflags(write=False)

    @property
    def preview(self) -> float:
        """How far ahead of a time the samples must reach [s]."""
        return self.n_preview * self.sample_period

    @property
    def history(self) -> float:
        """How far back the samples must reach [s]."""
        return self.n_history * self.sample_period

    @property
    def n_taps(self) -> int:
        return int(self.taps.shape[1])

    def effective_transfer(self, omega):
        """(X_pitch, X_yaw) the truncated, sampled filter realises at ω [rad/s]: Σ_j w_j e^{iωτ_j}."""
        w = np.asarray(omega, dtype=float)
        tau = (self.n_history - np.arange(self.n_taps)) * self.sample_period
        e = np.exp(1j * np.outer(w.reshape(-1), tau))
        xp, xy = e @ self.taps[0], e @ self.taps[1]
        return xp.reshape(w.shape), xy.reshape(w.shape)

    def moments_at(self, buffer, buffer_start: int, start: int, stop: int):
        """(M1, M3) [N m] at samples ``start`` … ``stop``−1 (arrays). ``buffer[i]`` is η [m] of sample
        ``buffer_start`` + i; it must hold samples start − n_history … stop − 1 + n_preview (ValueError
        otherwise, or on a non-finite sample in that span)."""
        buf = np.asarray(buffer, dtype=float).reshape(-1)
        start, stop, buffer_start = int(start), int(stop), int(buffer_start)
        lo = start - self.n_history - buffer_start
        hi = stop + self.n_preview - buffer_start
        if stop < start:
            raise ValueError(f"moments_at: stop {stop} < start {start}")
        if lo < 0 or hi > buf.size:
            raise ValueError(
                f"moments_at: samples {start}..{stop - 1} need samples {start - self.n_history}.."
                f"{stop - 1 + self.n_preview}, the buffer holds {buffer_start}..{buffer_start + buf.size - 1}")
        seg = buf[lo:hi]
        if not np.all(np.isfinite(seg)):
            bad = buffer_start + lo + int(np.flatnonzero(~np.isfinite(seg))[0])
            raise ValueError(f"moments_at: sample {bad} is not finite")
        m = _convolve(self.taps, seg, stop - start)
        return m[0], m[1]

    def samples_needed(self, start: int, stop: int) -> tuple[int, int]:
        """First and one-past-last sample index ``moments_at(…, start, stop)`` needs."""
        return int(start) - self.n_history, int(stop) + self.n_preview

    def table(self, stamps, eta, method: str = "cubic") -> TabulatedExcitation:
        """Moments at every sample of a record whose window is complete, as a TabulatedExcitation.

        ``stamps`` [s] must be consecutive multiples n·Δt of ``sample_period`` (within 1e-6 Δt), ``eta``
        the elevations [m] there. The table covers stamps[n_history] … stamps[−1 − n_preview]."""
        stamps = np.asarray(stamps, dtype=float).reshape(-1)
        eta = np.asarray(eta, dtype=float).reshape(-1)
        if stamps.size != eta.size:
            raise ValueError(f"table: {stamps.size} stamps but {eta.size} elevations")
        dt = self.sample_period
        index = np.rint(stamps / dt)
        if np.any(np.abs(stamps - index * dt) > 1e-6 * dt) or np.any(np.diff(index) != 1):
            raise ValueError(f"table: stamps must be consecutive multiples of sample_period = {dt} s")
        n_out = stamps.size - self.n_history - self.n_preview
        if n_out < 2:
            raise ValueError(f"table: {stamps.size} samples; need > {self.n_history + self.n_preview + 1} "
                             f"(preview {self.preview} s + history {self.history} s + 2 samples)")
        first = int(index[0])
        m1, m3 = self.moments_at(eta, first, first + self.n_history, first + self.n_history + n_out)
        t = (first + self.n_history + np.arange(n_out)) * dt
        return TabulatedExcitation(t, m1, m3, method=method)


def _convolve(taps: np.ndarray, seg: np.ndarray, n: int) -> np.ndarray:
    """out[:, k] = Σ_i taps[:, i] seg[k + i], k < n: taps added one at a time, in order, element-wise."""
    out = np.zeros((taps.shape[0], n))
    for i in range(taps.shape[1]):
        out += taps[:, i:i + 1] * seg[None, i:i + n]
    return out


def excitation_impulse_response(hydro, tau, d_omega: float | None = None) -> np.ndarray:
    """K_exc(τ) = (1/π) ∫_0^{ω_end} Re[X(ω) e^{−iωτ}] dω [N m per m per s] at τ [s]: shape (2, len(τ)).

    Trapezoid rule on a uniform ω grid from 0 to the taper end (X(0) taken as its limit ω → 0⁺); the
    step ``d_omega`` defaults to min(5e-3, 0.02/max|τ|) rad/s, i.e. ≤ 0.02 rad of phase per step.
    """
    tau = np.asarray(tau, dtype=float).reshape(-1)
    w_end = float(hydro.excitation_taper[1])
    t_max = float(np.max(np.abs(tau))) if tau.size else 0.0
    if d_omega is None:
        d_omega = min(5e-3, 0.02 / t_max) if t_max > 0 else 5e-3
    n = int(math.ceil(w_end / d_omega)) + 1
    w = np.linspace(0.0, w_end, n)
    weight = np.full(n, w[1] - w[0])
    weight[0] = weight[-1] = 0.5 * (w[1] - w[0])
    x_pitch, x_yaw = hydro.excitation_transfer(np.maximum(w, 1e-9 * w_end))
    x = np.vstack([x_pitch, x_yaw]) * weight / math.pi  # (2, n)
    out = np.empty((2, tau.size))
    for start in range(0, tau.size, 64):
        theta = np.outer(w, tau[start:start + 64])  # Re[X e^{−iθ}] = Re X cos θ + Im X sin θ
        out[:, start:start + 64] = x.real @ np.cos(theta) + x.imag @ np.sin(theta)
    return out
