"""The law's predictive mode: a receding-horizon choice of c_c from a model of the device run ahead of the clock
(pure; docs/control.md §2, "Predictive mode").

Every ``law_plan_every`` s the planner runs its model of the device ``law_plan_horizon`` s ahead once per
candidate c_c (``CANDIDATES``), each from the present state estimate, driven by the excitation the wave preview
gives, with the coupling driver's slew limit on the way to the candidate. It keeps the candidates whose share of
the horizon in the sync band (the 10 s trailing mean of |ψ̇| within ±25 % of ω0, continued from the ring speed
measured so far) is within ``law_plan_slack`` of the best share, and of those takes the one of most net energy
(generator energy plus the change of the spin energy). The choice is the law's target until the next one.

What it knows, all from the topic contract:

- **State** (``StateObserver``): the encoder angles of the last ``SPAN`` samples fitted by a cubic in time
  per joint (angles unwrapped), giving the angles and rates at the newest sample; the float's radiation states
  integrated from each interval's mean float rate (x' = A x + B·rate, the model's own realisation).
- **Sea** (``WavePreview``): the elevation samples of ``wave/elevation`` [m] on their grid; the excitation over the
  horizon needs them from ``history`` before the choice to ``horizon + preview`` after it (the excitation impulse
  response's windows, ``ElevationExcitation``). ω0 is ``law_plan_peak_frequency``, or when 0 the peak of the
  smoothed periodogram of the samples held (``peak_frequency``).
- **Plant**: the model of the device file the controller is given, with Jp and c_g identified online
  (``identify.py``) once the law uses them, else the controller's configured Jp and c_g; and with the float's
  inertia J1 identified online from the encoders and the preview (``identify_float.py``) when that is on, else
  the model's own.

Without a preview that covers the horizon (no wave stream, a gap, a short preview) no choice is made, and the
law's own command stands: the mode degrades to the law.
"""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import TimeoutError as FutureTimeout

import numpy as np

from gyropto_ros.control.identify import in_identified_range
from gyropto_ros.control.identify_float import FloatIdentifier
from gyropto_ros.metrics import SYNC_TOLERANCE, SYNC_WINDOW, sync_mask
from gyropto_ros.model.dynamics import GyroptoModel
from gyropto_ros.model.excitation import ElevationExcitation
from gyropto_ros.model.integrator import kernel_args, njit, rk4_kernel

TWO_PI = 2.0 * math.pi
CANDIDATES = (0.005, 0.0075, 0.01, 0.015, 0.02, 0.03, 0.052, 0.1)  # [N m s] the values compared at each choice
SPAN = 41  # samples of the cubic fit of each joint's angle (200 ms at 200 Hz)
DEGREE = 3  # of that fit (RMS rate errors on quantised angles, 200 Hz: 0.013 rad/s float, 0.02 ring and flywheel)
MAX_GAP = 0.05  # [s] a longer gap between samples restarts the fit
SLEW_STEP = 0.1  # [s] the slew toward a candidate is predicted in steps of this length
LOG = 8192  # samples logged: the sync window's ring speeds at up to 800 Hz
SPAN_MARGIN = 0.1  # [s] of elevation beyond what the horizon needs, either side (whole output periods round up)
PREVIEW_MEMORY = 200.0  # [s] elevation kept (the periodogram's record)
PEAK_SMOOTHING = 0.15  # [rad/s] width of the periodogram's moving average
READER_FITS = ("reader", "reader_driver")  # the float's fits that take the driver-gain reader's J1
DRIVER_FITS = ("joint_driver", "reader_driver")  # the float's fits that put the driver's gain in the model
PEAK_RANGE = (1.0, 15.0)  # [rad/s] where the peak is looked for
WAIT_LIMIT = 2.0  # [s] of wall time a measurement waits at most for a late choice (``Planner.poll`` with wait)


@njit(cache=True)
def _catch_up(log, unwrapped, ring, outputs, start, stop, carry, x, A, A2, A3, B, C, step_cache, phi, gamma):
    """Fold the logged samples ``start`` … ``stop`` − 1 (row k % len(log): stamp [s], five angles [rad]) into
    the observer's state: each sample's angles unwrapped (into ``unwrapped``), its interval's mean ring speed
    [rad/s] (into ``ring``; NaN where the sample starts a segment), and the radiation states ``x`` stepped
    through the interval with its mean float rates, their moments C·x [N m] (pitch, yaw; ``C`` (2, n)) at the
    sample into ``outputs``. ``carry``: [samples before ``start`` (0 or 1), the last
    stamp, its raw angles (5), its unwrapped angles (5), the last interval's mean rates (5)], updated in place.

    A sample starts a segment (the angles re-seeded unwrapped) when it is the first, or when its stamp is not
    0 < Δt ≤ ``MAX_GAP`` after the last; the radiation states then run on with the last rates over
    min(Δt, ``MAX_GAP``). Φ, Γ of a step of dt (``phi``, ``gamma``; dt ``step_cache[0]``) are made again only when
    dt changes: x ← Φ x + Γ v, Φ = I + dt A + dt²/2 A² + dt³/6 A³, Γ = (dt + dt²/2 A + dt³/6 A²) B (the
    third-order Taylor of the exact step: ≤ 1e-5 at 5 ms; A2, A3: A², A³)."""
    capacity = log.shape[0]
    n = x.shape[0]
    tmp = np.empty(n)
    for k in range(start, stop):
        row = k % capacity
        stamp = log[row, 0]
        has_last = carry[0] > 0.5
        gap = stamp - carry[1]
        segment = (not has_last) or not (0.0 < gap <= MAX_GAP)
        for j in range(5):
            raw = log[row, 1 + j]
            if segment:
                carry[7 + j] = raw
            else:
                step = raw - carry[2 + j]
                step -= TWO_PI * np.round(step / TWO_PI)
                carry[7 + j] += step
                carry[12 + j] = step / gap
            carry[2 + j] = raw
            unwrapped[row, j] = carry[7 + j]
        ring[row] = np.nan if segment else carry[14]
        dt = min(gap, MAX_GAP) if has_last else 0.0
        carry[0], carry[1] = 1.0, stamp
        if dt > 0.0:
            _radiation_step(x, tmp, dt, carry[12], carry[13], A, A2, A3, B, step_cache, phi, gamma)
        for c in range(2):
            acc = 0.0
            for i in range(n):
                acc += C[c, i] * x[i]
            outputs[row, c] = acc


@njit(cache=True)
def _radiation_step(x, tmp, dt, r1, r3, A, A2, A3, B, step_cache, phi, gamma):
    """x ← Φ x + Γ (r1, r3) over a step of ``dt`` [s], Φ and Γ made again when dt is not ``step_cache[0]``'s
    (``_catch_up``; ``tmp``: scratch of x's size)."""
    n = x.shape[0]
    if abs(dt - step_cache[0]) > 1e-9 * dt:  # (stamps n·T differ from T in their last bits)
        for i in range(n):
            for j in range(n):
                eye = 1.0 if i == j else 0.0
                phi[i, j] = eye + dt * A[i, j] + 0.5 * dt * dt * A2[i, j] + dt ** 3 / 6.0 * A3[i, j]
            for c in range(2):
                acc = 0.0
                for j in range(n):
                    eye = 1.0 if i == j else 0.0
                    acc += (dt * eye + 0.5 * dt * dt * A[i, j] + dt ** 3 / 6.0 * A2[i, j]) * B[j, c]
                gamma[i, c] = acc
        step_cache[0] = dt
    for i in range(n):
        acc = gamma[i, 0] * r1 + gamma[i, 1] * r3
        for j in range(n):
            acc += phi[i, j] * x[j]
        tmp[i] = acc
    for i in range(n):
        x[i] = tmp[i]


def compile_kernels(model) -> None:
    """Compile the mode's numba kernels (the candidates' scores, the observer's catch-up) for ``model`` now: the first
    choice would otherwise wait for them (a few seconds; once per machine with numba's cache)."""
    excitation = ElevationExcitation(model.hydro)
    dt = excitation.sample_period
    score_candidates(model, excitation, (dt * np.arange(excitation.n_taps + 2), np.zeros(excitation.n_taps + 2)),
                     excitation.history + dt, model.initial_state(), 0.001, 1, 1, 0.01, 0.01, (0.01,), 0, 1, 0.001,
                     (np.array([-0.001, 0.0]), np.zeros(2)), 1.0)
    observer = StateObserver(model)
    for k in range(2):
        observer.observe(0.005 * k, [0.0] * 5)
    _ = observer.radiation_state  # folds in the samples just logged


def net_energy(model, states: np.ndarray, period: float) -> float:
    """Net energy [J] of a predicted run (``states`` at ``period`` [s] spacing, the first the start): the generator's
    energy (trapezoid) plus the change of the spin energy (the flywheel's start energy is not harvest)."""
    power = model.generator_power(states)
    spin = model.spin_energy(states[[0, -1]])
    return float(np.sum(0.5 * (power[1:] + power[:-1])) * period) + float(spin[1] - spin[0])


def band_share(times: np.ndarray, ring: np.ndarray, omega0: float, start: int) -> float:
    """Share of the samples from ``start`` on in the sync band: the trailing mean of the ring speeds ``ring``
    [rad/s] at ``times`` [s] (the history before ``start`` included) within ±25 % of ``omega0``."""
    return float(np.mean(sync_mask(times, ring, omega0)[start:]))


def pick(candidates, slack: float) -> float:
    """The c_c of ``candidates`` ((in-band share, net energy, c_c) each) of most energy among those whose share is
    within ``slack`` of the best share (``math.inf``: energy alone)."""
    top = max(share for share, _, _ in candidates)
    return max((c for c in candidates if c[0] >= top - slack), key=lambda c: c[1])[2]


class StateObserver:
    """The model's state from the measured joint angles (contract order φ1, φ3, ψ, θ, ϑ).

    Per sample it only logs the stamp and the five angles (``LOG`` samples kept, a circular buffer); the rest is
    made from the log when the state is asked for (``state``, once per choice; or when the log is full), in one
    compiled call (``_catch_up``): the angles unwrapped, each interval's mean ring speed (the ring-speed history
    the band test continues), and the float's radiation states integrated from each interval's mean float rates
    (the angle's change over the interval: its quantisation noise does not accumulate, the integral telescopes)
    with the model's own realisation x' = A x + B (φ̇1, φ̇3). The cubic fit of the last ``SPAN`` samples then
    gives the angles and rates at the newest one."""

    def __init__(self, model):
        self.model = model
        rp, ry = model.rad_pitch, model.rad_yaw
        n = rp.n + ry.n
        A, B = np.zeros((n, n)), np.zeros((n, 2))
        A[:rp.n, :rp.n], A[rp.n:, rp.n:] = rp.A, ry.A
        B[:rp.n, 0], B[rp.n:, 1] = rp.B, ry.B
        C = np.zeros((2, n))
        C[0, :rp.n], C[1, rp.n:] = rp.C, ry.C
        self.radiation = (A, B)
        self.radiation_output = C
        self.powers = (A @ A, A @ A @ A)  # A², A³ of the steps' Taylor terms
        self.step_cache = np.zeros(1)  # [dt of Φ, Γ]
        self.phi, self.gamma = np.eye(n), np.zeros((n, 2))
        self.log = np.zeros((LOG, 6))  # sample k in row k % LOG: stamp [s], five angles [rad] as measured
        self.unwrapped = np.zeros((LOG, 5))  # [rad], rows of the samples folded in
        self.ring = np.zeros(LOG)  # the mean ring speed over each sample's interval [rad/s]; NaN: none
        self.outputs = np.zeros((LOG, 2))  # the radiation states' moments C·x at each sample (pitch, yaw) [N m]
        self.resets = -1  # how often the log was started again (sample numbers count from each start)
        self.carry = np.zeros(17)  # ``_catch_up``'s
        self.reset()

    def reset(self) -> None:
        self.resets += 1
        self.written = 0  # samples logged since the reset
        self.folded = 0  # of them, folded into the state (``_catch_up``)
        self.segment = 0  # the sample that started the present segment (the fit's samples are from there on)
        self.rated = 0  # samples with a ring speed (not the first of a segment)
        self.last_stamp: float | None = None
        self.carry[:] = 0.0
        self._radiation_state = np.zeros(self.radiation[0].shape[0])

    @property
    def count(self) -> int:
        """Samples in the fit (≤ ``SPAN``)."""
        return min(self.written - self.segment, SPAN)

    @property
    def ready(self) -> bool:
        return self.count == SPAN

    def observe(self, stamp: float, positions) -> None:
        p = positions
        if not math.isfinite(stamp + p[0] + p[1] + p[2] + p[3] + p[4]):  # a NaN or an infinity among them
            self.reset()
            return
        last = self.last_stamp
        if last is None or not 0.0 < stamp - last <= MAX_GAP:
            self.segment = self.written  # the fit restarts; the radiation states run on with the last rates
        else:
            self.rated += 1
        row = self.log[self.written % LOG]
        row[0] = stamp
        row[1:] = p[:5]
        self.written += 1
        self.last_stamp = stamp
        if self.written - self.folded == LOG:
            self._catch_up()

    @property
    def radiation_state(self) -> np.ndarray:
        """The float's radiation states at the newest sample."""
        self._catch_up()
        return self._radiation_state

    def _catch_up(self) -> None:
        if self.folded < self.written:
            (A, B), (A2, A3) = self.radiation, self.powers
            _catch_up(self.log, self.unwrapped, self.ring, self.outputs, self.folded, self.written, self.carry,
                      self._radiation_state, A, A2, A3, B, self.radiation_output, self.step_cache, self.phi,
                      self.gamma)
            self.folded = self.written

    def _rows(self, first: int) -> np.ndarray:
        """The log's rows of the samples ``first`` … newest (oldest first)."""
        return np.arange(first, self.written) % LOG

    @property
    def first_kept(self) -> int:
        """The oldest sample of the present segment still in the log (samples are numbered from the reset)."""
        return max(self.segment, self.written - LOG)

    def samples(self, first: int, stop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(stamps [s], unwrapped angles (n, 5) [rad], radiation moments C·x (n, 2) [N m]) of the samples
        ``first`` … ``stop`` − 1, copies (``first_kept`` ≤ first ≤ stop ≤ ``written``)."""
        if not self.first_kept <= first <= stop <= self.written:
            raise ValueError(f"samples {first}..{stop - 1}: the log holds {self.first_kept}..{self.written - 1}")
        self._catch_up()
        rows = np.arange(first, stop) % LOG
        return self.log[rows, 0], self.unwrapped[rows], self.outputs[rows]

    def ring_history(self, since: float) -> tuple[np.ndarray, np.ndarray]:
        """(stamps [s], mean ring speeds [rad/s]) of the samples logged after ``since`` [s] that have a ring
        speed, oldest first."""
        self._catch_up()
        rows = self._rows(max(self.written - LOG, 0))
        keep = rows[(self.log[rows, 0] > since) & np.isfinite(self.ring[rows])]
        return self.log[keep, 0].copy(), self.ring[keep].copy()

    def fit(self) -> tuple[np.ndarray, np.ndarray]:
        """(angles [rad], rates [rad/s]) at the newest sample: the cubic least-squares fit of the last ``SPAN``
        (``ready``)."""
        self._catch_up()
        order = self._rows(self.written - SPAN)
        tau = self.log[order, 0] - self.log[order[-1], 0]
        scale = max(-tau[0], 1e-9)  # in units of the span, for a well-conditioned basis
        basis = np.vstack([(tau / scale) ** d for d in range(DEGREE + 1)]).T
        coefficients = np.linalg.lstsq(basis, self.unwrapped[order], rcond=None)[0]
        return coefficients[0], coefficients[1] / scale

    def state(self) -> np.ndarray:
        """[φ1, φ3, ψ, ϑ, φ̇1, φ̇3, ψ̇, ϑ̇, radiation…] at the newest sample (4-DOF model layout; ``ready``)."""
        p, v = self.fit()
        return np.concatenate([[p[0], p[1], p[2], p[4], v[0], v[1], v[2], v[4]], self.radiation_state])


class WavePreview:
    """Elevation samples [m] on a grid of ``sample_period`` [s], the newest ``PREVIEW_MEMORY`` s of them."""

    def __init__(self, sample_period: float = 0.02):
        self.sample_period = float(sample_period)
        self.first: int | None = None  # grid index of eta[0]
        self.eta: list[float] = []
        self.rejected = 0

    def add(self, stamp: float, eta: float) -> bool:
        """One sample; False (counted in ``rejected``) when off the grid or not finite. A sample already held (a
        republished preview) changes nothing; a gap, or a step back before the buffer (a stream restarted, a bag
        replayed again), restarts the buffer from this sample."""
        dt = self.sample_period
        if not (math.isfinite(stamp) and math.isfinite(eta)):
            self.rejected += 1
            return False
        index = round(stamp / dt)
        if abs(stamp - index * dt) > 1e-6 * dt:
            self.rejected += 1
            return False
        if self.first is not None and self.first <= index <= self.first + len(self.eta) - 1:
            return True
        if self.first is None or index != self.first + len(self.eta):
            self.first, self.eta = index, []
        self.eta.append(float(eta))
        excess = len(self.eta) - int(PREVIEW_MEMORY / dt)
        if excess > 0:
            del self.eta[:excess]
            self.first += excess
        return True

    def covers(self, start: float, end: float) -> bool:
        if self.first is None:
            return False
        dt = self.sample_period
        return self.first * dt <= start and (self.first + len(self.eta) - 1) * dt >= end

    def samples(self, start: float, end: float) -> tuple[np.ndarray, np.ndarray]:
        """(stamps, η) of the grid samples from ``start`` to ``end`` [s] (``covers`` them)."""
        dt = self.sample_period
        i0 = int(math.floor(start / dt + 1e-9)) - self.first
        i1 = int(math.ceil(end / dt - 1e-9)) - self.first
        return (self.first + np.arange(i0, i1 + 1)) * dt, np.asarray(self.eta[i0:i1 + 1])

    def peak_frequency(self) -> float:
        """The peak [rad/s] of the periodogram of the samples held (``peak_frequency``)."""
        return peak_frequency(self.eta, self.sample_period)


def peak_frequency(eta, sample_period: float) -> float:
    """The peak [rad/s] of the periodogram of the elevation samples ``eta`` [m] (``sample_period`` [s] apart),
    smoothed over ``PEAK_SMOOTHING``; NaN with fewer than 60 s of them."""
    dt = sample_period
    n = len(eta)
    if n * dt < 60.0:
        return float("nan")
    x = np.asarray(eta) - np.mean(eta)
    power = np.abs(np.fft.rfft(x * np.hanning(n))) ** 2
    omega = 2.0 * math.pi * np.fft.rfftfreq(n, dt)
    width = max(1, int(round(PEAK_SMOOTHING / (omega[1] - omega[0]))))
    smooth = np.convolve(power, np.ones(width) / width, mode="same")
    inside = (omega >= PEAK_RANGE[0]) & (omega <= PEAK_RANGE[1])
    return float(omega[inside][np.argmax(smooth[inside])])


@dataclasses.dataclass
class Choice:
    """One choice: when [s] (the stamp of the measurement it was made from), the c_c chosen [N m s], each
    candidate's in-band share and net energy [J] over the horizon (in ``CANDIDATES`` order), and the ω0 [rad/s] of
    the band."""

    stamp: float
    coupling_cc: float
    shares: tuple[float, ...]
    energies: tuple[float, ...]
    omega0: float
    plant: tuple[float, ...] = (math.nan,) * 4  # the model run's (``Request.plant``)


@dataclasses.dataclass
class Request:
    """What one choice needs, copied at the measurement it is made from: ``Planner.evaluate`` reads nothing else,
    so it may run on a worker thread while the measurements go on."""

    stamp: float  # [s] of the measurement
    state: np.ndarray  # the model's state there (``StateObserver.state``)
    command: float  # [N m s] the c_c commanded there
    held: float  # [N m s] the target in effect until the choice takes effect (the last choice, or the law's)
    delay: float  # [s] from ``stamp`` to the measurement at which the choice takes effect
    # (Jp [kg m²], c_g [N m s] as the law has them, J1 [kg m²] the float's inertia, g the coupling driver's gain:
    # the model runs Jp·g, c_g·g and applied c_c = g × command)
    plant: tuple[float, float, float, float]
    horizon: float  # [s]
    slack: float
    rate_max: float  # [N m s / s] the coupling driver's slew limit
    omega0: float  # [rad/s]; NaN: the periodogram peak of ``record``
    record: list[float] | None  # the preview's samples [m] (for that periodogram), else None
    history: tuple[np.ndarray, np.ndarray]  # the ring speeds [rad/s] at their stamps [s] in the sync window
    elevation: tuple[np.ndarray, np.ndarray]  # the preview's (stamps [s], η [m]) the horizon needs
    candidates: tuple[float, ...]
    ensemble: tuple[float, ...] = (1.0,)  # factors on the float's J1: each candidate's score is its mean over them


class _Evaluated:
    """A choice evaluated at once, with the interface of a ``concurrent.futures.Future`` that is done."""

    def __init__(self, evaluate, request):
        self.value, self.error = None, None
        try:
            self.value = evaluate(request)
        except Exception as exc:  # noqa: BLE001 - handed on as a Future's would be, by result()
            self.error = exc

    def done(self) -> bool:
        return True

    def result(self, timeout=None):
        if self.error is not None:
            raise self.error
        return self.value

    def cancel(self) -> bool:
        return False


class Planner:
    """The predictive mode's choice (module docstring). ``model``: the controller's ``GyroptoModel`` of the
    device (4-DOF); ``step``: the prediction's integration step [s]; ``executor``: where the choices are
    evaluated, an object with ``submit(fn, arg)`` returning a ``concurrent.futures.Future`` (a one-thread
    ``ThreadPoolExecutor`` in the node), or None: at once, in the call that asks for them.

    A choice made from the measurement at ``stamp`` takes effect at the first measurement at or after ``stamp +
    delay`` (``poll``), whichever thread evaluated it, so that where the evaluation keeps up the commands do not
    depend on how fast it runs; the prediction holds the target in effect until then."""

    def __init__(self, model, step: float = 0.001, executor=None):
        if model.dof != 4:
            raise ValueError("the predictive mode needs the 4-DOF model")
        self.model = model
        self.step = float(step)
        self.executor = executor
        self.observer = StateObserver(model)
        self.preview = WavePreview()
        self.filter = ElevationExcitation(model.hydro, self.preview.sample_period)
        self.float = FloatIdentifier(model, 1.0, 120.0)  # window and memory set by each request that uses it
        self.gain_float: FloatIdentifier | None = None  # the driver-gain reader's (a request's ``gain_reader``)
        self.float_failures = 0  # its updates that raised (the rows before stand; the model keeps what it had)
        self.driver_gain = math.nan  # the coupling driver's gain the float's identification gives (NaN: none yet)
        self.last_float_failure = ""
        self.next_choice: float | None = None
        self.choice: Choice | None = None
        self.pending: tuple[Request, object] | None = None  # (request, future) of the choice being evaluated
        self.evaluating = None  # the future of the last evaluation submitted (pending, or given up and still running)
        self.overdue = False  # the pending choice's moment has passed and its evaluation is not done
        self.late = 0  # choices that took effect after their moment (their evaluation was not done in time)
        self.failures = 0  # evaluations that raised (the law's target stood)
        self.last_failure = ""
        self._models: dict = {}

    def reset(self) -> None:
        """After a time jump or a fault: the state estimate and the choice are forgotten (the preview is kept)."""
        self.observer.reset()
        self.next_choice = None
        self.drop()

    def drop(self) -> None:
        """No choice in effect, and none pending (an evaluation under way is left to finish, unused)."""
        if self.pending is not None:
            self.pending[1].cancel()
        self.choice, self.pending, self.overdue = None, None, False

    def observe(self, stamp: float, positions) -> None:
        self.observer.observe(stamp, positions)

    def needs(self, stamp: float, horizon: float) -> tuple[float, float]:
        """The span of elevation stamps [s] a choice at ``stamp`` needs."""
        return (stamp - self.filter.history - SPAN_MARGIN,
                stamp + horizon + self.filter.preview + SPAN_MARGIN)

    def can_choose(self, stamp: float, horizon: float) -> bool:
        """The state estimate is there and the preview covers what a choice at ``stamp`` needs (cheap)."""
        return self.observer.ready and self.observer.rated > 1 and self.preview.covers(*self.needs(stamp, horizon))

    def due(self, stamp: float) -> bool:
        return self.next_choice is None or stamp >= self.next_choice - 1e-9

    def model_for(self, plant: tuple):
        """The device model with (Jp [kg m²], c_g [N m s]) = ``plant`` and, when it has a third entry, the float's
        inertia J1 [kg m²] (its own part ``inertia_float_lever`` set so; to 0.01 kg m²) (the last few kept)."""
        device = self.model.device
        float_lever = device.inertia_float_lever
        if len(plant) > 2 and plant[2] != device.inertia_float:
            float_lever = round(plant[2] - (device.inertia_float - device.inertia_float_lever), 2)
        key = (round(plant[0], 6), round(plant[1], 9), float_lever)
        if key not in self._models:
            device = dataclasses.replace(device, inertia_flywheel_polar=plant[0], generator_cg=plant[1],
                                         inertia_float_lever=float_lever)
            if len(self._models) > 8:
                self._models.clear()
            self._models[key] = GyroptoModel(device, self.model.hydro, dof=4)
        return self._models[key]

    def request(self, stamp: float, command: float, held: float, plant: tuple[float, float], every: float,
                horizon: float, slack: float, rate_max: float, delay: float = 0.0, peak_frequency: float = 0.0,
                candidates=CANDIDATES, identify_float: tuple | None = None, spread: float = 0.0,
                gain_reader: tuple | None = None) -> Request | None:
        """What a choice at ``stamp`` [s] needs (``Request``), the next one due ``every`` s later; None when the
        state estimate or the preview is not there (``can_choose``). ``identify_float``: (window [s], memory [s],
        min time [s], fit[, the rates' span in samples each side[, their method]]) of the float's identification
        (``FloatIdentifier``: the samples since the last request go in; fit "inertia": the model takes J1 alone,
        "joint": the J1 of J1 and Jp fitted together,
        "joint_driver": that J1 and the two Jp's ratio as the coupling driver's gain, "reader": the J1 of the
        driver-gain reader's joint fit, which needs ``gain_reader``, "reader_driver": that J1 and the reader's
        driver gain, both of one fit), or None (or a window of 0):
        the model's own J1 and a gain of 1. ``spread`` > 0: each candidate is scored by the mean over models whose
        J1 is × (1 − spread, 1, 1 + spread) (an ensemble, for a J1 known to a few per cent). ``gain_reader``:
        (span, the reader's flywheel Jp [kg m²] or None) of the driver-gain reader, a second float identification
        (the joint fit, quartic slopes over span samples each side) whose Jp over that flywheel Jp is the driver's
        gain (``driver_gain``, and the model's with "joint_driver" or "reader_driver") in place of the two Jp's of
        the control's identifications; None: those. Cheap: the fit, the identification's new windows and copies of the
        buffers."""
        if not self.can_choose(stamp, horizon):
            return None
        self.next_choice = stamp + every
        float_inertia, driver_gain = self.model.device.inertia_float, 1.0
        if identify_float is not None and identify_float[0] > 0.0:
            window, memory, min_time, fit, *rates = identify_float
            self.float.configure(window, memory, *rates)
            self._update_float(self.float, plant[0])
            joint_inertia, flywheel = self.float.inertia_and_flywheel(min_time)
            # the coupling driver's gain, the ratio of the two Jp (a diagnostic whatever the fit): the control's
            # pair's, or the reader's (whose joint J1 the fits "reader" and "reader_driver" take)
            reader_inertia = None
            if gain_reader is None:
                if fit in READER_FITS:
                    raise ValueError(f'the float\'s fit "{fit}" needs the driver-gain reader (gain_reader)')
                self.gain_float = None
                self.driver_gain = math.nan if flywheel is None else flywheel / plant[0]
            else:
                span, reader_flywheel = gain_reader
                if self.gain_float is None:
                    self.gain_float = FloatIdentifier(self.model, window, memory, int(span), "quartic")
                self.gain_float.configure(window, memory, int(span), "quartic")
                self._update_float(self.gain_float, plant[0])
                reader_inertia, gyroscopic = self.gain_float.inertia_and_flywheel(min_time)
                self.driver_gain = (math.nan if gyroscopic is None or reader_flywheel is None
                                    else gyroscopic / reader_flywheel)
            if fit == "inertia":
                float_inertia = self.float.inertia(min_time)
            elif fit in READER_FITS:
                float_inertia = reader_inertia
            else:
                float_inertia = joint_inertia
            if fit in DRIVER_FITS and in_identified_range(self.driver_gain):
                driver_gain = self.driver_gain
        return Request(float(stamp), self.observer.state(), float(command), float(held), float(delay),
                       (float(plant[0]), float(plant[1]), float(float_inertia), float(driver_gain)),
                       float(horizon), float(slack), float(rate_max),
                       peak_frequency if peak_frequency > 0.0 else float("nan"),
                       None if peak_frequency > 0.0 else list(self.preview.eta),
                       self.observer.ring_history(stamp - SYNC_WINDOW),
                       self.preview.samples(*self.needs(stamp, horizon)), tuple(candidates),
                       (1.0 - spread, 1.0, 1.0 + spread) if spread > 0.0 else (1.0,))

    def _update_float(self, identifier: FloatIdentifier, flywheel_polar: float) -> None:
        """``identifier``'s update from the log and the preview; one that raises is counted and its rows so far
        stand."""
        try:
            identifier.update(self.observer, self.preview, self.filter, flywheel_polar)
        except Exception as exc:  # noqa: BLE001 - the identification is optional
            identifier.start = None  # its next windows start afresh
            self.float_failures += 1
            self.last_float_failure = f"{type(exc).__name__}: {exc}"

    def submit(self, request: Request) -> None:
        """Evaluate ``request`` (on the executor, or at once): its choice is pending until ``poll`` applies it."""
        if self.executor is None:
            future = _Evaluated(self.evaluate, request)
        else:
            try:
                future = self.executor.submit(self.evaluate, request)
            except RuntimeError as exc:  # an executor shut down (the node going away): no choice, the law's target
                self._fail(f"not evaluated: {exc}")
                return
        self.pending, self.overdue, self.evaluating = (request, future), False, future

    def idle(self) -> bool:
        """No choice pending, and the executor's last evaluation (one given up included) is over: a new request
        does not queue behind one still running."""
        return self.pending is None and (self.evaluating is None or self.evaluating.done())

    def poll(self, stamp: float, wait: bool, give_up: float = math.inf) -> bool:
        """At the measurement at ``stamp`` [s]: the pending choice takes effect once its moment (its stamp +
        delay) has come and its evaluation is done, or, with ``wait``, the moment it is done (this call waits for
        it, at most ``WAIT_LIMIT`` s of wall time). An evaluation that raised, one waited for in vain, or one not
        done ``give_up`` s of stamps after its moment leaves no choice (the law's target), counted in
        ``failures``. True when a choice (or its failure) took effect."""
        if self.pending is None:
            return False
        request, future = self.pending
        moment = request.stamp + request.delay
        if stamp < moment - 1e-9:
            return False
        if not (wait or future.done()):
            if not self.overdue:
                self.late += 1
                self.overdue = True
            if stamp - moment < give_up:
                return False
            future.cancel()
            self._fail(f"not done {give_up:g} s after its moment (the choice made at {request.stamp:.3f} s)")
            return True
        self.pending, self.overdue = None, False
        try:
            self.choice = future.result(timeout=WAIT_LIMIT)
        except FutureTimeout:
            future.cancel()
            self._fail(f"not done after {WAIT_LIMIT:g} s of waiting (the choice made at {request.stamp:.3f} s)")
        except Exception as exc:  # noqa: BLE001 - the law's own target stands; the diagnostics say why
            self._fail(f"{type(exc).__name__}: {exc}")
        return True

    def _fail(self, why: str) -> None:
        self.choice, self.pending, self.overdue = None, None, False
        self.failures += 1
        self.last_failure = why

    def choose(self, stamp: float, command: float, plant: tuple[float, float], every: float, horizon: float,
               slack: float, rate_max: float, peak_frequency: float = 0.0, candidates=CANDIDATES) -> Choice | None:
        """A choice at ``stamp`` [s] made and taken at once from the present command [N m s] and ``plant`` (Jp,
        c_g); None (and the previous choice dropped) when the state estimate, the preview or ω0 is not there."""
        request = self.request(stamp, command, command, plant, every, horizon, slack, rate_max, 0.0, peak_frequency,
                               candidates)
        self.choice = None if request is None else self.evaluate(request)
        return self.choice

    def evaluate(self, request: Request) -> Choice | None:
        """The choice ``request`` asks for (None when ω0 cannot be had from the preview). Reads only
        ``request`` and the planner's fixed parts (its models and filter): safe on a worker thread."""
        r = request
        omega0 = r.omega0 if r.record is None else peak_frequency(r.record, self.preview.sample_period)
        if not omega0 > 0.0:
            return None
        flywheel_polar, generator_cg, float_inertia, gain = r.plant  # gain: applied c_c = gain × command
        history_t, history_v = r.history
        # the prediction's output period: the measurements' mean period over the ring-speed history
        period = max((history_t[-1] - history_t[0]) / max(len(history_t) - 1, 1), 1e-3)
        n_sub = max(1, int(math.ceil(period / self.step - 1e-9)))
        periods = max(1, int(math.ceil(r.horizon / period - 1e-9)))
        scores = [score_candidates(
            self.model_for((gain * flywheel_polar, gain * generator_cg, factor * float_inertia)), self.filter,
            r.elevation, r.stamp, r.state, period, n_sub, periods, gain * r.command, gain * r.held,
            [gain * c for c in r.candidates], int(round(r.delay / period)), max(1, int(round(SLEW_STEP / period))),
            gain * r.rate_max * SLEW_STEP, r.history, omega0) for factor in r.ensemble]
        shares, energies = (tuple(np.mean([s[k] for s in scores], axis=0).tolist()) for k in (0, 1))  # over models
        scored = list(zip(shares, energies, r.candidates, strict=True))
        return Choice(r.stamp, float(pick(scored, slack=r.slack)), shares, energies, omega0, r.plant)


def score_candidates(model, excitation, elevation, stamp: float, x0, period: float, n_sub: int, periods: int,
                     command: float, held: float, candidates, delay_periods: int, slew_periods: int, slew: float,
                     history, omega0: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(in-band shares, net energies [J]) of the ``candidates`` [N m s], each one advance of ``model`` from the
    state ``x0`` at ``stamp`` [s] over ``periods`` output periods [s] of ``n_sub`` RK4 steps each, with c_c per
    period ``slew_schedule(command, held, candidate, periods, delay_periods, slew_periods, slew)``.

    The excitation is ``excitation`` (an ``ElevationExcitation``) of the ``elevation`` (stamps [s] on its grid,
    η [m]), its table's cubic at the advance's stage times (``ElevationExcitation.table`` then ``moments``, written
    out). The share is ``band_share`` of the ring speed (``history``: (stamps [s], ring speeds [rad/s]) before
    ``stamp``, then the prediction's at the output instants) from the first output instant on; the energy is
    ``net_energy`` of the run. All of it is one compiled call that releases the GIL."""
    stamps, eta = elevation
    dt = excitation.sample_period
    shares, energies = np.empty(len(candidates)), np.empty(len(candidates))
    _score_candidates(np.array(x0, dtype=float), float(stamp), float(period), int(n_sub), int(periods),
                      np.ascontiguousarray(excitation.taps), np.ascontiguousarray(eta, dtype=float),
                      int(round(stamps[0] / dt)), float(dt), int(excitation.n_history), float(command),
                      float(held), np.asarray(candidates, dtype=float), int(delay_periods), int(slew_periods),
                      float(slew), kernel_args(model), _energy_terms(model),
                      np.ascontiguousarray(history[0], dtype=float), np.ascontiguousarray(history[1], dtype=float),
                      float(omega0), shares, energies)
    return tuple(shares.tolist()), tuple(energies.tolist())


def _energy_terms(model) -> tuple[float, float, float, float, float]:
    """(c_g [N m s], 1 when the generator is on the flywheel else 0, N, ½ J2r, ½ Jp [kg m²]) of ``model``: its
    generator power and spin energy as ``_score_candidates`` computes them (``GyroptoModel.generator_power``,
    ``spin_energy``)."""
    device = model.device
    return (float(device.generator_cg), 1.0 if model.generator_location == "flywheel" else 0.0,
            float(device.gear_ratio), 0.5 * device.inertia_ring_free, 0.5 * device.inertia_flywheel_polar)


@njit(cache=True, nogil=True)
def _stage_moments(taps, eta, first, dt, n_history, t0, h, n):
    """(m1, m3) [N m] at the 2n + 1 stage times t0 + k h/2 of an advance of n steps h [s]: the moments of the
    elevation samples ``eta`` [m] (sample ``first`` at first·dt [s]) by the impulse response's ``taps``
    (``ElevationExcitation``: the same sums in the same order), on a cubic Hermite table through them with
    second-order finite-difference slopes (``TabulatedExcitation``, ``hermite_slopes``, ``Hermite``), the times
    held inside the table."""
    n_nodes = eta.shape[0] - taps.shape[1] + 1
    nodes = np.empty(n_nodes)
    values = np.zeros((2, n_nodes))
    for k in range(n_nodes):
        nodes[k] = (first + n_history + k) * dt
    for i in range(taps.shape[1]):
        for c in range(2):
            for k in range(n_nodes):
                values[c, k] += taps[c, i] * eta[k + i]
    slopes = np.empty((2, n_nodes))
    for c in range(2):
        y = values[c]
        for k in range(1, n_nodes - 1):
            a, b = nodes[k] - nodes[k - 1], nodes[k + 1] - nodes[k]
            slopes[c, k] = (a * a * y[k + 1] - b * b * y[k - 1] + (b * b - a * a) * y[k]) / (a * b * (a + b))
        a, b = nodes[1] - nodes[0], nodes[2] - nodes[1]
        slopes[c, 0] = (-(2 * a + b) * b * y[0] + (a + b) ** 2 * y[1] - a * a * y[2]) / (a * b * (a + b))
        a, b = nodes[-2] - nodes[-3], nodes[-1] - nodes[-2]
        slopes[c, -1] = (b * b * y[-3] - (a + b) ** 2 * y[-2] + (2 * b + a) * a * y[-1]) / (a * b * (a + b))
    out = np.empty((2, 2 * n + 1))
    i = 0
    for k in range(2 * n + 1):
        t = min(max(t0 + 0.5 * h * k, nodes[0]), nodes[-1])
        while i < n_nodes - 2 and nodes[i + 1] <= t:
            i += 1
        step = nodes[i + 1] - nodes[i]
        x = t - nodes[i]
        for c in range(2):
            y0, s0, s1 = values[c, i], slopes[c, i], slopes[c, i + 1]
            dy = (values[c, i + 1] - y0) / step
            c2 = (3 * dy - 2 * s0 - s1) / step
            c3 = (s0 + s1 - 2 * dy) / (step * step)
            out[c, k] = ((c3 * x + c2) * x + s0) * x + y0
    return out[0], out[1]


@njit(cache=True, nogil=True)
def _score_candidates(x0, stamp, period, n_sub, periods, taps, eta, first, dt, n_history, command, held, candidates,
                      delay_periods, slew_periods, slew, model_args, energy_terms, history_t, history_v, omega0,
                      shares, energies):
    """``score_candidates`` into ``shares`` and ``energies``."""
    p, Ap, Bp, Cp, Dp, Ay, By, Cy, Dy = model_args
    cg, on_flywheel, gear_ratio, half_ring, half_flywheel = energy_terms
    n = periods * n_sub
    h = periods * period / n  # the step of ``Stepper`` over the horizon
    m1, m3 = _stage_moments(taps, eta, first, dt, n_history, stamp, h, n)
    n_hist = history_t.shape[0]
    times = np.empty(n_hist + periods)
    times[:n_hist] = history_t
    for k in range(periods):
        times[n_hist + k] = stamp + period * (k + 1)
    ring = np.empty(n_hist + periods)
    ring[:n_hist] = history_v
    cum = np.empty(n_hist + periods)  # the trailing mean's trapezoid integral (``metrics.trailing_mean``)
    cc = np.empty(n)
    record = np.empty((periods, x0.shape[0]))
    x = np.empty(x0.shape[0])
    for j in range(candidates.shape[0]):
        values = slew_schedule(command, held, candidates[j], periods, delay_periods, slew_periods, slew)
        for k in range(n):
            cc[k] = values[k // n_sub]
        x[:] = x0
        rk4_kernel(x, h, n, m1, m3, cc, p, Ap, Bp, Cp, Dp, Ay, By, Cy, Dy, n_sub, record)
        # net energy: the generator's (trapezoid) plus the change of the spin energy
        speed = x0[7] if on_flywheel > 0.5 else gear_ratio * x0[6]
        last = cg * speed * speed
        energy = 0.0
        for k in range(periods):
            speed = record[k, 7] if on_flywheel > 0.5 else gear_ratio * record[k, 6]
            power = cg * speed * speed
            energy += 0.5 * (power + last) * period
            last = power
            ring[n_hist + k] = record[k, 6]
        end = record[periods - 1]
        energies[j] = energy + (half_ring * end[6] ** 2 + half_flywheel * end[7] ** 2) - (
            half_ring * x0[6] ** 2 + half_flywheel * x0[7] ** 2)
        # in-band share from the first output instant on: |trailing mean| within the tolerance of omega0
        cum[0] = 0.0
        for k in range(1, ring.shape[0]):
            cum[k] = cum[k - 1] + 0.5 * (ring[k] + ring[k - 1]) * (times[k] - times[k - 1])
        first_in_window = 0
        inside = 0
        for k in range(ring.shape[0]):
            while times[first_in_window] < times[k] - SYNC_WINDOW:
                first_in_window += 1
            if k < n_hist:
                continue
            span = times[k] - times[first_in_window]
            mean = (cum[k] - cum[first_in_window]) / span if span > 0.0 else ring[k]
            if abs(abs(mean) - omega0) <= SYNC_TOLERANCE * omega0:
                inside += 1
        shares[j] = inside / periods


@njit(cache=True, nogil=True)
def slew_schedule(command: float, held: float, cc: float, periods: int, delay_periods: int, slew_periods: int,
                  slew: float) -> np.ndarray:
    """The c_c [N m s] per output period of a candidate: from ``command``, toward ``held`` until ``delay_periods``,
    then toward ``cc``; each step toward a target moves by at most ``slew`` and lasts ``slew_periods`` (the last
    step of a phase may be cut short by its end); a target reached is held."""
    values = np.empty(periods)
    value = command
    switch = min(delay_periods, periods)
    for phase in range(2):
        start, stop, target = (0, switch, held) if phase == 0 else (switch, periods, cc)
        k = start
        while k < stop:
            if value != target:
                value = min(max(target, value - slew), value + slew)
                length = slew_periods
            else:
                length = stop - k
            values[k:min(k + length, stop)] = value
            k += length
    return values
