"""Slip estimator: a linear time-varying Kalman filter on the encoder angles.

State ``x = [θ, θ̇, θ̈, ϑ, ϑ̇]``: spin-axis angle, speed and acceleration, flywheel angle and speed
[rad, rad/s, rad/s²]. Measurements: the spin-axis and flywheel encoder angles ``z = [θ, ϑ]`` [rad].

Process model (continuous time, the flywheel equation of docs/model.md §5 with the gyroscopic ``u̇`` term unmodelled):

    θ⃛ = w_θ                                   white jerk, density ``spin_axis_jerk_density`` [rad²/s⁵]
    ϑ̈ = −(c_c (ϑ̇ − θ̇) + c_g ϑ̇) / Jp + w_ϑ      c_c = the *applied* coupling, density
                                                ``flywheel_accel_density`` [rad²/s³]

It is discretised exactly for each sample interval (Van Loan), so irregular sample times and gaps are
just longer predictions ("predict-only through gaps"); between the c_c values of a fine grid the
discretisation is interpolated (see ``transition``). Encoder noise: quantisation ``(2π/counts)²/12``
plus ``encoder_noise²``. Angles: the innovation is wrapped to (−π, π], so encoders that report wrapped
angles and encoders that count on are handled alike; this needs the motion between samples to be
predicted to better than π (a re-initialisation is forced when the predicted angle spread exceeds
``AMBIGUOUS_ANGLE_STD``). Slip ``ϑ̇ − θ̇`` [rad/s] and its variance follow from the state and covariance.

The filter's two steps are written out here (``_Kalman.predict`` in numpy, ``kalman_update`` in floats, or
``update_arrays`` compiled by numba, bit for bit the same, with ``compiled``), so the controller starts without
importing filterpy and scipy.stats for two matrix products (the start-up cost: docs/benchmarks.md).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from gyropto_ros.control.config import ControllerConfig

N_STATES = 5
SPIN_ANGLE, SPIN_SPEED, SPIN_ACCEL, FLY_ANGLE, FLY_SPEED = range(N_STATES)
AMBIGUOUS_ANGLE_STD = math.pi / 3  # [rad] beyond this a wrapped innovation may pick the wrong turn
_AMBIGUOUS_VARIANCE = AMBIGUOUS_ANGLE_STD**2
_TWO_PI = 2.0 * math.pi
DT_RESOLUTION = 1e-6  # [s] sample intervals are discretised to the microsecond (see transition)
CC_GRID = 1e-3  # [N m s] c_c spacing of the exact discretisations, linear in between (see transition)
CACHE_SIZE = 1024  # recent (dt, c_c grid interval) discretisations kept
ADAPTATION_STEP = 10.0  # largest (z² − 1) one sample may feed into the noise adaptation
ADAPTATION_MAX = 1.0e4  # largest process-noise scale


def wrap(angle):
    """Angle(s) wrapped to [−π, π) [rad]."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def _wrap1(angle: float) -> float:
    """One angle wrapped to [−π, π) [rad] (scalar fast path of ``wrap``)."""
    return (angle + math.pi) % _TWO_PI - math.pi


def _remember(cache: dict, key, value):
    """Store ``value`` under ``key``, the oldest entry dropped beyond ``CACHE_SIZE``; returns ``value``."""
    if len(cache) >= CACHE_SIZE:
        cache.pop(next(iter(cache)))
    cache[key] = value
    return value


def _expm(m: np.ndarray, norm: float) -> np.ndarray:
    """exp(m) for a Van Loan block matrix: scaling and squaring of a Taylor series whose order makes the
    truncation < 1e-16 relative. ``norm`` bounds the dynamics blocks only: the noise blocks enter exp(m)
    linearly, so they do not set the scaling."""
    squarings = max(0, int(math.ceil(math.log2(norm / 0.25)))) if norm > 0.25 else 0
    a = m / (2.0**squarings) if squarings else m
    x = norm / (2.0**squarings)
    order, term = 1, x
    while term > 1e-16 and order < 12:
        order += 1
        term *= x / order
    eye = np.eye(len(m))
    out = eye + a / order
    for k in range(order - 1, 0, -1):
        out = eye + (a @ out) / k
    for _ in range(squarings):
        out = out @ out
    return out


class Estimate(NamedTuple):
    """What the controller knows about the speeds [rad/s] and their variances [rad²/s²] (immutable; a named
    tuple, built in half the time of a frozen dataclass, once per measurement)."""

    spin_axis_speed: float
    flywheel_speed: float
    slip: float
    spin_axis_speed_variance: float
    flywheel_speed_variance: float
    slip_variance: float

    @property
    def slip_std(self) -> float:
        return math.sqrt(max(self.slip_variance, 0.0))


class _Kalman:
    """State ``x`` (column), covariance ``P``, encoder noise variance ``r`` (both encoders alike). The
    prediction is two matrix products; the update (``kalman_update``) is written in floats."""

    def __init__(self):
        self.x = np.zeros((N_STATES, 1))
        self.P = np.eye(N_STATES)
        self.r = 1.0

    def predict(self, F: np.ndarray, Q: np.ndarray) -> None:
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q


def kalman_update(x: list, p: list, y_spin: float, y_fly: float, s_inv: tuple) -> tuple[list, list]:
    """The Kalman update of state ``x`` and covariance ``p`` (lists of floats, rows) with the innovations of the
    two encoder angles; ``s_inv`` = (spin-spin, spin-fly, fly-fly) entries of the inverse of their covariance S,
    the row and column of an angle left out zero (then this is the one-angle update exactly). Returns the new
    (x, p).

    H selects the two angle states, so H P is two rows of P and, P being symmetric, P Hᵀ their transpose:
    K = P Hᵀ S⁻¹ is two columns of five. With the optimal gain the Joseph form (I − K H) P (I − K H)ᵀ + K R Kᵀ
    equals P − K H P, which is symmetric: computed on the upper triangle and mirrored. In floats, not numpy:
    numpy's per-call cost (1–2 µs on the 2-core machine) made the update's ten small array operations the
    largest part of the controller's time per measurement (docs/benchmarks.md)."""
    spin, fly = p[SPIN_ANGLE], p[FLY_ANGLE]
    i_ss, i_sf, i_ff = s_inv
    k_spin = [a * i_ss + b * i_sf for a, b in zip(spin, fly, strict=True)]
    k_fly = [a * i_sf + b * i_ff for a, b in zip(spin, fly, strict=True)]
    x = [xi + ks * y_spin + kf * y_fly for xi, ks, kf in zip(x, k_spin, k_fly, strict=True)]
    new = [[0.0] * N_STATES for _ in range(N_STATES)]
    for i in range(N_STATES):
        ks, kf, row = k_spin[i], k_fly[i], p[i]
        for j in range(i, N_STATES):
            new[i][j] = new[j][i] = row[j] - ks * spin[j] - kf * fly[j]
    return x, new


def update_arrays(x, p, r, spin_axis, flywheel, use_spin, use_fly, ambiguous, out):
    """``SlipEstimator.step`` after the prediction, on the arrays in place: the state ``x`` (5 × 1) and covariance
    ``p`` (5 × 5) with encoder noise variance ``r``, the angles [rad] and which of them to use, ``ambiguous`` the
    angle variance beyond which the turn is ambiguous; ``out`` gets (spin-axis and flywheel innovations in units
    of their standard deviations, NIS). Returns 0 (updated, or predicted only), 1 (the angle ambiguous: nothing
    computed, nothing changed) or 2 (the result not finite).

    The same operations in the same order as the float path (``kalman_update`` and the lines around it in
    ``step``), so that the results agree to every bit (tested); written for numba (``compiled_update``): the step,
    prediction included, then takes 12.5 µs at the median against the float path's 28 µs (docs/control.md §6)."""
    if max(p[SPIN_ANGLE, SPIN_ANGLE], p[FLY_ANGLE, FLY_ANGLE]) > ambiguous:
        return 1
    y_spin = (spin_axis - x[SPIN_ANGLE, 0] + math.pi) % _TWO_PI - math.pi  # _wrap1, written out for numba
    y_fly = (flywheel - x[FLY_ANGLE, 0] + math.pi) % _TWO_PI - math.pi
    s_spin, s_fly = p[SPIN_ANGLE, SPIN_ANGLE] + r, p[FLY_ANGLE, FLY_ANGLE] + r
    s_cross = p[SPIN_ANGLE, FLY_ANGLE]
    det = s_spin * s_fly - s_cross * s_cross
    out[0] = abs(y_spin) / math.sqrt(s_spin)
    out[1] = abs(y_fly) / math.sqrt(s_fly)
    out[2] = (y_spin * y_spin * s_fly - 2.0 * y_spin * y_fly * s_cross + y_fly * y_fly * s_spin) / det
    if use_spin or use_fly:
        if use_spin and use_fly:
            i_ss, i_sf, i_ff = s_fly / det, -s_cross / det, s_spin / det
        elif use_spin:
            i_ss, i_sf, i_ff = 1.0 / s_spin, 0.0, 0.0
            y_fly = 0.0
        else:
            i_ss, i_sf, i_ff = 0.0, 0.0, 1.0 / s_fly
            y_spin = 0.0
        spin, fly = p[SPIN_ANGLE].copy(), p[FLY_ANGLE].copy()
        for i in range(N_STATES):  # row i's upper triangle is still the old P's when row i is reached
            ks = spin[i] * i_ss + fly[i] * i_sf
            kf = spin[i] * i_sf + fly[i] * i_ff
            x[i, 0] = x[i, 0] + ks * y_spin + kf * y_fly
            for j in range(i, N_STATES):
                v = p[i, j] - ks * spin[j] - kf * fly[j]
                p[i, j] = v
                p[j, i] = v
    x[SPIN_ANGLE, 0] = (x[SPIN_ANGLE, 0] + math.pi) % _TWO_PI - math.pi
    x[FLY_ANGLE, 0] = (x[FLY_ANGLE, 0] + math.pi) % _TWO_PI - math.pi
    total_x = 0.0
    for i in range(N_STATES):
        total_x += x[i, 0]
    total_p = 0.0
    for i in range(N_STATES):
        row = 0.0
        for j in range(N_STATES):
            row += p[i, j]
        total_p += row
    return 0 if math.isfinite(total_x + total_p) else 2


@lru_cache(maxsize=1)
def compiled_update():
    """``update_arrays`` compiled by numba (cached on disk) and called once, or None without numba; once per
    process."""
    from gyropto_ros.model.integrator import HAVE_NUMBA, njit

    if not HAVE_NUMBA:
        return None
    kernel = njit(cache=True)(update_arrays)
    kernel(np.zeros((N_STATES, 1)), np.eye(N_STATES), 1.0, 0.0, 0.0, True, True, 1.0, np.empty(3))
    return kernel


class SlipEstimator:
    """Kalman filter on encoder angles; see the module docstring. ``step`` once per measurement.

    ``compiled``: the update after the prediction by ``update_arrays`` compiled with numba (bit for bit the float
    path's, ~16 µs less per measurement). Alone, numba's import and the kernel's first load from numba's cache take
    0.6–0.8 s of the start; after the predictive mode's kernels about 10 ms, so the controller takes it with the
    mode only. Without numba the float path."""

    def __init__(self, config: ControllerConfig, compiled: bool = False):
        self.kf = _Kalman()
        self._kernel = compiled_update() if compiled else None
        self._out = np.empty(3)
        self.configure(config)
        self.stamp: float | None = None
        self.nis: float = float("nan")
        self.innovation_sigma: tuple[float, float] = (float("nan"), float("nan"))  # (spin_axis, flywheel)
        self.adaptation: tuple[float, float] = (1.0, 1.0)  # process-noise scale (spin_axis, flywheel), see _adapt

    def configure(self, config: ControllerConfig) -> None:
        """Take new noise and rig parameters; the state is kept."""
        self.config = config
        q = 2.0 * math.pi / config.counts_per_rev
        self.kf.r = q * q / 12.0 + config.encoder_noise**2
        self._cache, self._points = {}, {}  # per (dt steps, c_c grid interval), per (dt steps, grid point)
        self._parts = None

    @property
    def initialised(self) -> bool:
        return self.stamp is not None

    def reset(self) -> None:
        """Forget everything: the next measurement initialises the filter."""
        self.stamp = None
        self.nis = float("nan")

    def _initialise(self, stamp: float, spin_axis: float, flywheel: float) -> None:
        c = self.config
        self.kf.x = np.array([[wrap(spin_axis)], [0.0], [0.0], [wrap(flywheel)], [0.0]])
        r = self.kf.r
        self.kf.P = np.diag([r, c.initial_speed_std**2, c.initial_accel_std**2, r, c.initial_speed_std**2])
        self.stamp = stamp
        self.nis = float("nan")
        self.innovation_sigma = (float("nan"), float("nan"))
        self.adaptation = (1.0, 1.0)

    def _van_loan_parts(self) -> tuple[np.ndarray, np.ndarray]:
        """Van Loan's block matrix per unit dt, split as ``base + coupling_cc · per_cc``. Its three block rows
        are ``[−A, Q_spin, Q_fly; 0, Aᵀ, 0; 0, 0, Aᵀ]``: one exponential gives the discrete noise of the spin
        axis and of the flywheel apart (the discrete Q is linear in each density, so the adapted densities
        scale them without a new exponential)."""
        c = self.config
        jp = c.inertia_flywheel_polar
        a0 = np.zeros((N_STATES, N_STATES))
        a0[SPIN_ANGLE, SPIN_SPEED] = a0[SPIN_SPEED, SPIN_ACCEL] = a0[FLY_ANGLE, FLY_SPEED] = 1.0
        a0[FLY_SPEED, FLY_SPEED] = -c.generator_cg / jp
        a1 = np.zeros((N_STATES, N_STATES))
        a1[FLY_SPEED, SPIN_SPEED], a1[FLY_SPEED, FLY_SPEED] = 1.0 / jp, -1.0 / jp
        n = N_STATES
        base, per_cc = np.zeros((3 * n, 3 * n)), np.zeros((3 * n, 3 * n))
        for block, a in ((base, a0), (per_cc, a1)):
            block[:n, :n], block[n:2 * n, n:2 * n], block[2 * n:, 2 * n:] = -a, a.T, a.T
        base[SPIN_ACCEL, n + SPIN_ACCEL] = c.spin_axis_jerk_density
        base[FLY_SPEED, 2 * n + FLY_SPEED] = c.flywheel_accel_density
        return base, per_cc

    def transition(self, dt: float, coupling_cc: float) -> tuple[np.ndarray, np.ndarray]:
        """Discretisation (F, Q) over ``dt`` [s] with the applied ``coupling_cc`` [N m s] (Van Loan), the
        process noise densities scaled by the adaptation factors ``adaptation`` (spin_axis, flywheel).

        ``dt`` is taken to the microsecond (``DT_RESOLUTION``; at 70 rad/s that moves a prediction by
        < 4e-5 rad, a tenth of the encoder's quantisation noise), so that a fixed-rate stream, whose stamp
        differences wobble in the last float digits, and a jittery rig hit the cache of recent discretisations
        (``CACHE_SIZE``). In ``coupling_cc``, (F, Q) are exact on a grid of ``CC_GRID`` and linear in between:
        F and Q are smooth in c_c, so the interpolation errs by ≈ CC_GRID²/8 · |∂²F/∂c_c²|, which grows as
        dt² (at the placeholder Jp: < 1e-9 of F over a 5 ms interval, a few 1e-6 over a 0.3 s gap), and a c_c
        that moves every sample costs two array operations instead of matrix exponentials."""
        f, q_spin, q_fly = self._discretised(dt, coupling_cc)
        return f, self.adaptation[0] * q_spin + q_fly  # the flywheel's density is not adapted (``_adapt``)

    def _discretised(self, dt: float, coupling_cc: float) -> np.ndarray:
        """(F, Q of the spin-axis noise, Q of the flywheel noise), stacked, over ``dt`` at ``coupling_cc``."""
        steps = round(dt / DT_RESOLUTION)
        grid = coupling_cc / CC_GRID
        cell = math.floor(grid)
        key = (steps, cell)
        hit = self._cache.get(key)
        if hit is None:
            lower, upper = self._grid_point(steps, cell), self._grid_point(steps, cell + 1)
            hit = _remember(self._cache, key, (lower, upper - lower))
        lower, slope = hit
        weight = grid - cell
        return lower + weight * slope if weight > 0.0 else lower

    def _grid_point(self, steps: int, cell: int) -> np.ndarray:
        """``_exact`` at the grid's c_c ``cell`` · CC_GRID, cached: c_c moving on into the next grid interval
        shares the boundary's exponential with the interval it leaves."""
        hit = self._points.get((steps, cell))
        if hit is None:
            hit = _remember(self._points, (steps, cell), self._exact(steps * DT_RESOLUTION, cell * CC_GRID))
        return hit

    def _exact(self, dt: float, coupling_cc: float) -> np.ndarray:
        """(F, Q_spin, Q_fly) stacked, over ``dt`` at ``coupling_cc`` exactly: one 15×15 matrix exponential."""
        if self._parts is None:
            self._parts = self._van_loan_parts()
        base, per_cc = self._parts
        jp, n = self.config.inertia_flywheel_polar, N_STATES
        norm = dt * max(1.0 + abs(coupling_cc) / jp, 1.0 + abs(coupling_cc + self.config.generator_cg) / jp)
        e = _expm((base + coupling_cc * per_cc) * dt, norm)
        f = e[n:2 * n, n:2 * n].T
        out = np.empty((3, n, n))
        out[0] = f
        for i, block in ((1, e[:n, n:2 * n]), (2, e[:n, 2 * n:])):
            qd = f @ block
            out[i] = 0.5 * (qd + qd.T)
        return out

    def step(self, stamp: float, spin_axis: float, flywheel: float, coupling_cc: float,
             use: tuple[bool, bool] = (True, True)) -> str | None:
        """Predict to ``stamp`` [s] (from the last one) with the applied ``coupling_cc`` [N m s] over the
        interval, then update with the encoder angles [rad] that ``use`` allows (spin_axis, flywheel: an
        encoder sample judged implausible is left out; none: prediction only). Returns a reason string when
        the filter (re)initialised instead, else None. Stamps must not go back (the controller checks).

        ``innovation_sigma`` (spin_axis, flywheel) is each innovation in units of its predicted standard
        deviation and ``nis`` their normalised square, before the update."""
        if self.stamp is None:
            if not all(use):
                return "waiting for plausible encoder samples"
            self._initialise(stamp, spin_axis, flywheel)
            return "initialised"
        dt = stamp - self.stamp
        kf = self.kf
        if dt > 0.0:
            f, qd = self.transition(dt, coupling_cc)
            kf.predict(F=f, Q=qd)
        if self._kernel is not None:
            return self._step_compiled(stamp, spin_axis, flywheel, use)
        x, p = kf.x.ravel().tolist(), kf.P.tolist()  # floats from here on (see ``kalman_update``)
        if max(p[SPIN_ANGLE][SPIN_ANGLE], p[FLY_ANGLE][FLY_ANGLE]) > _AMBIGUOUS_VARIANCE:
            return self._ambiguous(stamp, spin_axis, flywheel, use)
        # the innovation wrapped to the turn nearest the prediction (encoders that wrap or count on alike)
        y_spin = _wrap1(spin_axis - x[SPIN_ANGLE])
        y_fly = _wrap1(flywheel - x[FLY_ANGLE])
        s_spin, s_fly = p[SPIN_ANGLE][SPIN_ANGLE] + kf.r, p[FLY_ANGLE][FLY_ANGLE] + kf.r
        s_cross = p[SPIN_ANGLE][FLY_ANGLE]
        det = s_spin * s_fly - s_cross * s_cross
        self.innovation_sigma = (abs(y_spin) / math.sqrt(s_spin), abs(y_fly) / math.sqrt(s_fly))
        self.nis = (y_spin * y_spin * s_fly - 2.0 * y_spin * y_fly * s_cross + y_fly * y_fly * s_spin) / det
        self.stamp = stamp
        if use[0] or use[1]:
            self._adapt(use)
            if use[0] and use[1]:
                x, p = kalman_update(x, p, y_spin, y_fly, (s_fly / det, -s_cross / det, s_spin / det))
            elif use[0]:
                x, p = kalman_update(x, p, y_spin, 0.0, (1.0 / s_spin, 0.0, 0.0))
            else:
                x, p = kalman_update(x, p, 0.0, y_fly, (0.0, 0.0, 1.0 / s_fly))
        x[SPIN_ANGLE], x[FLY_ANGLE] = _wrap1(x[SPIN_ANGLE]), _wrap1(x[FLY_ANGLE])
        if not math.isfinite(sum(x) + sum(map(sum, p))):  # NaN/Inf anywhere propagates
            self._initialise(stamp, spin_axis, flywheel)
            return "filter diverged"
        kf.x, kf.P = np.array(x).reshape(N_STATES, 1), np.array(p)
        return None

    def _ambiguous(self, stamp: float, spin_axis: float, flywheel: float, use: tuple[bool, bool]) -> str | None:
        """The predicted angles too uncertain for a wrapped innovation: predicted on while an encoder is left out,
        else re-initialised from the angles."""
        if not all(use):
            self.stamp = stamp
            return None
        self._initialise(stamp, spin_axis, flywheel)
        return "angle ambiguous after a gap"

    def _step_compiled(self, stamp: float, spin_axis: float, flywheel: float, use: tuple[bool, bool]) -> str | None:
        """``step`` after the prediction, by the compiled ``update_arrays`` on the filter's arrays."""
        kf, out = self.kf, self._out
        code = self._kernel(kf.x, kf.P, kf.r, spin_axis, flywheel, use[0], use[1], _AMBIGUOUS_VARIANCE, out)
        if code == 1:
            return self._ambiguous(stamp, spin_axis, flywheel, use)
        self.innovation_sigma = (float(out[0]), float(out[1]))
        self.nis = float(out[2])
        self.stamp = stamp
        if use[0] or use[1]:
            self._adapt(use)
        if code == 2:
            self._initialise(stamp, spin_axis, flywheel)
            return "filter diverged"
        return None

    def _adapt(self, use: tuple[bool, bool]) -> None:
        """Covariance matching of the spin axis: its white-jerk density is scaled so that its squared normalised
        innovation averages about 1 (the density tuned in a calm sea is 25–100× overconfident in an energetic
        one: docs/control.md). Multiplicative, bounded per sample (``ADAPTATION_STEP``), between 1 (the
        configured density is the floor) and ``ADAPTATION_MAX``, time constant ``adaptation_window``
        samples; a spin-axis sample left out does not adapt. The flywheel's model is physics (c_c, c_g, Jp)
        and stays as configured, so its innovations keep judging the two encoders against each other."""
        if not use[0]:
            return
        z = self.innovation_sigma[0]
        step = min(max(z * z - 1.0, -1.0), ADAPTATION_STEP)
        scale = min(max(self.adaptation[0] * math.exp(step / self.config.adaptation_window), 1.0), ADAPTATION_MAX)
        self.adaptation = (scale, 1.0)

    def estimate(self) -> Estimate:
        if self.stamp is None:
            nan = float("nan")
            return Estimate(nan, nan, nan, nan, nan, nan)
        x, p = self.kf.x.ravel().tolist(), self.kf.P.tolist()  # floats: one conversion each
        spin, fly = x[SPIN_SPEED], x[FLY_SPEED]
        var_spin, var_fly, cov = p[SPIN_SPEED][SPIN_SPEED], p[FLY_SPEED][FLY_SPEED], p[FLY_SPEED][SPIN_SPEED]
        return Estimate(spin_axis_speed=spin, flywheel_speed=fly, slip=fly - spin, spin_axis_speed_variance=var_spin,
                        flywheel_speed_variance=var_fly, slip_variance=var_fly + var_spin - 2.0 * cov)

    @property
    def state(self) -> np.ndarray:
        return self.kf.x[:, 0].copy()

    @property
    def covariance(self) -> np.ndarray:
        return self.kf.P.copy()
