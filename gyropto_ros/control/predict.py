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
  (``identify.py``) once the law uses them, else the controller's configured Jp and c_g.

Without a preview that covers the horizon (no wave stream, a gap, a short preview) no choice is made, and the
law's own command stands: the mode degrades to the law.
"""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import TimeoutError as FutureTimeout

import numpy as np

from gyropto_ros.metrics import SYNC_WINDOW, sync_mask
from gyropto_ros.model.dynamics import GyroptoModel
from gyropto_ros.model.excitation import ElevationExcitation
from gyropto_ros.model.integrator import Stepper, njit

TWO_PI = 2.0 * math.pi
CANDIDATES = (0.005, 0.0075, 0.01, 0.015, 0.02, 0.03, 0.052, 0.1)  # [N m s] the values compared at each choice
SPAN = 41  # samples of the cubic fit of each joint's angle (200 ms at 200 Hz)
DEGREE = 3  # of that fit (RMS rate errors on quantised angles, 200 Hz: 0.013 rad/s float, 0.02 ring and flywheel)
MAX_GAP = 0.05  # [s] a longer gap between samples restarts the fit
SLEW_STEP = 0.1  # [s] the slew toward a candidate is predicted in steps of this length
RING_CAPACITY = 8192  # ring speeds kept: the sync window's at up to 800 Hz
INTERVALS = 1024  # sample intervals kept before the radiation states are stepped through them
SPAN_MARGIN = 0.1  # [s] of elevation beyond what the horizon needs, either side (whole output periods round up)
PREVIEW_MEMORY = 200.0  # [s] elevation kept (the periodogram's record)
PEAK_SMOOTHING = 0.15  # [rad/s] width of the periodogram's moving average
PEAK_RANGE = (1.0, 15.0)  # [rad/s] where the peak is looked for
WAIT_LIMIT = 2.0  # [s] of wall time a measurement waits at most for a late choice (``Planner.poll`` with wait)


@njit(cache=True)
def _step_radiation(x, A, A2, A3, B, intervals, count, step_cache, phi, gamma):
    """Step the radiation states ``x`` (in place) through the first ``count`` rows (dt, φ̇1, φ̇3) of
    ``intervals`` (A2, A3: A², A³); ``phi``, ``gamma`` (in place) are the step of dt ``step_cache[0]``, made again
    when dt changes."""
    n = x.shape[0]
    tmp = np.empty(n)
    for k in range(count):
        dt = intervals[k, 0]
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
        r1, r3 = intervals[k, 1], intervals[k, 2]
        for i in range(n):
            acc = gamma[i, 0] * r1 + gamma[i, 1] * r3
            for j in range(n):
                acc += phi[i, j] * x[j]
            tmp[i] = acc
        for i in range(n):
            x[i] = tmp[i]


def compile_kernels(model) -> None:
    """Compile the mode's numba kernels (the integrator's, the radiation steps') for ``model`` now: the first
    choice would otherwise compile them in a measurement callback (~1 s; once per machine with numba's cache)."""
    Stepper(model, 0.001).advance(0.0, model.initial_state(), 0.002, 0.01)
    observer = StateObserver(model)
    for k in range(2):
        observer.observe(0.005 * k, [0.0] * 5)
    _ = observer.radiation_state  # steps through the interval just kept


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

    Per sample it only unwraps the angles, keeps the last ``SPAN`` of them, and keeps each interval's mean float
    rates (the angle's change over the interval: its quantisation noise does not accumulate, the integral
    telescopes), through which the radiation states are stepped; the steps and the cubic fit that gives the angles
    and rates at the newest sample are made when the state is asked for (``state``, once per choice)."""

    def __init__(self, model):
        self.model = model
        # both radiation realisations as one system x' = A x + B (φ̇1, φ̇3), stepped over dt with the rates held:
        # x ← Φ x + Γ v, Φ = I + dt A + dt²/2 A² + dt³/6 A³, Γ = (dt + dt²/2 A + dt³/6 A²) B (the third-order Taylor
        # of the exact step: ≤ 1e-5 at 5 ms), made again only when dt changes. The intervals (dt, φ̇1, φ̇3) are kept
        # per sample and stepped through in one compiled call when the state is asked for (or the buffer is full)
        rp, ry = model.rad_pitch, model.rad_yaw
        n = rp.n + ry.n
        A, B = np.zeros((n, n)), np.zeros((n, 2))
        A[:rp.n, :rp.n], A[rp.n:, rp.n:] = rp.A, ry.A
        B[:rp.n, 0], B[rp.n:, 1] = rp.B, ry.B
        self.radiation = (A, B)
        self.powers = (A @ A, A @ A @ A)  # A², A³ of Φ's and Γ's Taylor terms
        self.step_cache = np.zeros(1)  # [dt of Φ, Γ]
        self.phi, self.gamma = np.eye(n), np.zeros((n, 2))
        self.intervals = np.zeros((INTERVALS, 3))  # (dt, φ̇1, φ̇3) not yet stepped through
        self.reset()

    def reset(self) -> None:
        self.stamps = np.zeros(SPAN)  # a circular buffer: sample k in row k % SPAN
        self.angles = np.zeros((SPAN, 5))  # unwrapped
        self.written = 0  # samples written since the reset
        self.count = 0  # samples in the fit (≤ SPAN)
        self.last_raw: list[float] | None = None
        self.unwrapped = [0.0] * 5
        self.mean_rates = [0.0] * 5  # over the last interval [rad/s]
        self._radiation_state = np.zeros(self.radiation[0].shape[0])
        self.pending_intervals = 0
        self.last_stamp: float | None = None

    @property
    def ready(self) -> bool:
        return self.count == SPAN

    def observe(self, stamp: float, positions) -> None:
        # plain floats: five values per sample cost less than numpy's per-call overhead
        a = [float(p) for p in positions[:5]]
        if not math.isfinite(sum(a)):  # a NaN or an infinity among them
            self.reset()
            return
        if self.last_stamp is not None and not 0.0 < stamp - self.last_stamp <= MAX_GAP:
            self.count = 0  # the fit restarts; the radiation states run on with the last rates
            self.last_raw = None
        dt = 0.0 if self.last_stamp is None else min(stamp - self.last_stamp, MAX_GAP)
        if self.last_raw is None:
            self.unwrapped = a
        else:
            steps = [x - y for x, y in zip(a, self.last_raw, strict=True)]
            steps = [s - TWO_PI * round(s / TWO_PI) for s in steps]
            self.unwrapped = [u + s for u, s in zip(self.unwrapped, steps, strict=True)]
            self.mean_rates = [s / dt for s in steps]
        self.last_raw, self.last_stamp = a, float(stamp)
        row = self.written % SPAN
        self.stamps[row] = stamp
        self.angles[row] = self.unwrapped
        self.written += 1
        self.count = min(self.count + 1, SPAN)
        if dt > 0.0:
            interval = self.intervals[self.pending_intervals]
            interval[0], interval[1], interval[2] = dt, self.mean_rates[0], self.mean_rates[1]
            self.pending_intervals += 1
            if self.pending_intervals == INTERVALS:
                self._catch_up()

    @property
    def radiation_state(self) -> np.ndarray:
        """The float's radiation states at the newest sample."""
        self._catch_up()
        return self._radiation_state

    def _catch_up(self) -> None:
        if self.pending_intervals:
            (A, B), (A2, A3) = self.radiation, self.powers
            _step_radiation(self._radiation_state, A, A2, A3, B, self.intervals, self.pending_intervals,
                            self.step_cache, self.phi, self.gamma)
            self.pending_intervals = 0

    def fit(self) -> tuple[np.ndarray, np.ndarray]:
        """(angles [rad], rates [rad/s]) at the newest sample: the cubic least-squares fit of the last ``SPAN``
        (``ready``)."""
        order = (self.written + np.arange(SPAN)) % SPAN  # oldest first
        tau = self.stamps[order] - self.stamps[order[-1]]
        scale = max(-tau[0], 1e-9)  # in units of the span, for a well-conditioned basis
        basis = np.vstack([(tau / scale) ** d for d in range(DEGREE + 1)]).T
        coefficients = np.linalg.lstsq(basis, self.angles[order], rcond=None)[0]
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


@dataclasses.dataclass
class Request:
    """What one choice needs, copied at the measurement it is made from: ``Planner.evaluate`` reads nothing else,
    so it may run on a worker thread while the measurements go on."""

    stamp: float  # [s] of the measurement
    state: np.ndarray  # the model's state there (``StateObserver.state``)
    command: float  # [N m s] the c_c commanded there
    held: float  # [N m s] the target in effect until the choice takes effect (the last choice, or the law's)
    delay: float  # [s] from ``stamp`` to the measurement at which the choice takes effect
    plant: tuple[float, float]  # (Jp [kg m²], c_g [N m s])
    horizon: float  # [s]
    slack: float
    rate_max: float  # [N m s / s] the coupling driver's slew limit
    omega0: float  # [rad/s]; NaN: the periodogram peak of ``record``
    record: list[float] | None  # the preview's samples [m] (for that periodogram), else None
    history: tuple[np.ndarray, np.ndarray]  # the ring speeds [rad/s] at their stamps [s] in the sync window
    elevation: tuple[np.ndarray, np.ndarray]  # the preview's (stamps [s], η [m]) the horizon needs
    candidates: tuple[float, ...]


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
        # the ring's speed [rad/s] at the measurements [s] (a circular buffer: no allocation per sample)
        self.ring_stamps, self.ring_rates = np.full(RING_CAPACITY, -np.inf), np.zeros(RING_CAPACITY)
        self.ring_count = 0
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
        self.ring_stamps[:], self.ring_count = -np.inf, 0
        self.next_choice = None
        self.drop()

    def drop(self) -> None:
        """No choice in effect, and none pending (an evaluation under way is left to finish, unused)."""
        if self.pending is not None:
            self.pending[1].cancel()
        self.choice, self.pending, self.overdue = None, None, False

    def observe(self, stamp: float, positions) -> None:
        self.observer.observe(stamp, positions)
        if self.observer.count > 1:  # the ring's mean speed over the interval (its 10 s mean is exact)
            i = self.ring_count % RING_CAPACITY
            self.ring_stamps[i], self.ring_rates[i] = stamp, self.observer.mean_rates[2]
            self.ring_count += 1

    def needs(self, stamp: float, horizon: float) -> tuple[float, float]:
        """The span of elevation stamps [s] a choice at ``stamp`` needs."""
        return (stamp - self.filter.history - SPAN_MARGIN,
                stamp + horizon + self.filter.preview + SPAN_MARGIN)

    def can_choose(self, stamp: float, horizon: float) -> bool:
        """The state estimate is there and the preview covers what a choice at ``stamp`` needs (cheap)."""
        return self.observer.ready and self.ring_count > 1 and self.preview.covers(*self.needs(stamp, horizon))

    def due(self, stamp: float) -> bool:
        return self.next_choice is None or stamp >= self.next_choice - 1e-9

    def model_for(self, plant: tuple[float, float]):
        """The device model with (Jp [kg m²], c_g [N m s]) = ``plant`` (the last few kept)."""
        key = (round(plant[0], 6), round(plant[1], 9))
        if key not in self._models:
            device = dataclasses.replace(self.model.device, inertia_flywheel_polar=plant[0], generator_cg=plant[1])
            if len(self._models) > 8:
                self._models.clear()
            self._models[key] = GyroptoModel(device, self.model.hydro, dof=4)
        return self._models[key]

    def request(self, stamp: float, command: float, held: float, plant: tuple[float, float], every: float,
                horizon: float, slack: float, rate_max: float, delay: float = 0.0, peak_frequency: float = 0.0,
                candidates=CANDIDATES) -> Request | None:
        """What a choice at ``stamp`` [s] needs (``Request``), the next one due ``every`` s later; None when the
        state estimate or the preview is not there (``can_choose``). Cheap: the fit and copies of the buffers."""
        if not self.can_choose(stamp, horizon):
            return None
        order = np.argsort(self.ring_stamps)  # oldest first; the unfilled slots (-inf) ahead of them
        recent = order[self.ring_stamps[order] > stamp - SYNC_WINDOW]
        self.next_choice = stamp + every
        return Request(float(stamp), self.observer.state(), float(command), float(held), float(delay),
                       (float(plant[0]), float(plant[1])), float(horizon), float(slack), float(rate_max),
                       peak_frequency if peak_frequency > 0.0 else float("nan"),
                       None if peak_frequency > 0.0 else list(self.preview.eta),
                       (self.ring_stamps[recent], self.ring_rates[recent]),
                       self.preview.samples(*self.needs(stamp, horizon)), tuple(candidates))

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
        model = self.model_for(r.plant)
        stamp, horizon, (history_t, history_v) = r.stamp, r.horizon, r.history
        # the prediction's output period: the measurements' mean period over the ring-speed history
        period = max((history_t[-1] - history_t[0]) / max(len(history_t) - 1, 1), 1e-3)
        n_sub = max(1, int(math.ceil(period / self.step - 1e-9)))
        stepper = Stepper(model, period / n_sub)
        periods = max(1, int(math.ceil(horizon / period - 1e-9)))
        duration = periods * period
        # the excitation's moments once, on the stage grid all the candidates' advances share
        excitation = _OnGrid(self.filter.table(*r.elevation), stepper.stage_times(stamp, duration))
        x0 = r.state
        times = np.concatenate([history_t, stamp + period * np.arange(1, periods + 1)])
        scored = []
        for cc in r.candidates:
            # one advance over the horizon, c_c per step: the slew toward the target held until the choice takes
            # effect, then toward cc, which is held (the kernel runs without the GIL: the measurements go on)
            values = slew_schedule(r.command, r.held, cc, periods, int(round(r.delay / period)),
                                   max(1, int(round(SLEW_STEP / period))), r.rate_max * SLEW_STEP)
            rec, _, _ = stepper.run(stamp, x0, duration, np.repeat(values, n_sub), excitation, record_every=n_sub)
            states = np.vstack([x0[None, :], rec])
            ring = np.concatenate([history_v, model.joint_velocities(states[1:])[:, 2]])
            scored.append((band_share(times, ring, omega0, len(history_v)), net_energy(model, states, period), cc))
        return Choice(stamp, float(pick(scored, slack=r.slack)), tuple(s[0] for s in scored),
                      tuple(s[1] for s in scored), omega0)


def slew_schedule(command: float, held: float, cc: float, periods: int, delay_periods: int, slew_periods: int,
                  slew: float) -> np.ndarray:
    """The c_c [N m s] per output period of a candidate: from ``command``, toward ``held`` until ``delay_periods``,
    then toward ``cc``; each step toward a target moves by at most ``slew`` and lasts ``slew_periods`` (the last
    step of a phase may be cut short by its end); a target reached is held."""
    values = np.empty(periods)
    value = command
    for start, stop, target in ((0, min(delay_periods, periods), held), (min(delay_periods, periods), periods, cc)):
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


class _OnGrid:
    """An excitation's moments computed once on one stage grid, for the several advances over that grid."""

    def __init__(self, excitation, stage_times: np.ndarray):
        self.stage_times = stage_times
        self.values = excitation.moments(stage_times)

    def moments(self, t):
        if not np.array_equal(t, self.stage_times):
            raise ValueError("the moments were computed for another stage grid")
        return self.values
