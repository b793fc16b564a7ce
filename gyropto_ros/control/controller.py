"""``Controller``: estimator + law + watchdog behind one pure method, called by the node and the batch twin.

    out = Controller(config).on_measurement(stamp, positions, cc_applied, arrival)
    out.coupling_cc      # the command [N m s]: always the one to send
    out.estimate         # speeds, slip and variances (estimator.Estimate)
    out.diagnostics      # flat dict for /diagnostics
    level, message, values = controller.diagnostics()

``positions`` are the encoder angles [rad] in contract joint order (float_pitch, float_yaw, ring, spin_axis,
flywheel); the estimator uses spin_axis and flywheel. ``cc_applied`` is the c_c the hardware applied over the
interval that ends at ``stamp`` [N m s], reported with the measurement, or None when the rig does not report
it (the controller's own last command stands in, and the diagnostics say so). ``arrival`` is the caller's
clock at reception [s] (the node's clock; the batch twin passes nothing and the stamp stands in). Rules
(docs/control.md, "Safety"):

- a stamp or angle that is NaN/Inf, an angle beyond ``MAX_ABS_ANGLE``, a repeated or zero stamp: the sample
  is rejected, named and counted, and answered with the held command (the safe one once stale);
- a stamp back in time, forward by more than ``time_jump_forward``, or leaping ahead of its arrival
  (``watchdog.judge_stamp``): estimator and law restart from this sample, named and counted;
- an encoder sample that implies an impossible acceleration (control/health.py) is left out of the estimate;
  ``fault_outliers`` of them within ``fault_window`` samples: an encoder fault, named; the estimator restarts
  and the fault holds until ``fault_recovery_samples`` consistent samples in a row;
- whenever the estimate is not trusted (waiting, restarted and not yet converged, fault, stale) the command is
  the safe c_c, at once: the one exception to the rate limit;
- otherwise the command follows the law's target by at most ``coupling_cc_rate_max`` times the time since the
  last command [arrival clock; capped at ``watchdog_timeout``], across rejects, restarts and recoveries;
- ``on_timer(now)`` runs the watchdog: stale → the safe c_c at once.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple, Sequence

from gyropto_ros import levels
from gyropto_ros.contract import FLYWHEEL, FLYWHEEL_INDEX, JOINT_NAMES, SPIN_AXIS, SPIN_AXIS_INDEX
from gyropto_ros.control.config import ControllerConfig
from gyropto_ros.control.estimator import Estimate, SlipEstimator
from gyropto_ros.control.health import EncoderCheck, wrap_angle
from gyropto_ros.control.law import CouplingLaw
from gyropto_ros.control.watchdog import DROPPED, STALE, Watchdog, judge_stamp

MAX_ABS_ANGLE = 1.0e9  # [rad] sanity bound on encoder angles (163 days at 70 rad/s of an unwrapped count)
ENCODERS = ((SPIN_AXIS_INDEX, SPIN_AXIS), (FLYWHEEL_INDEX, FLYWHEEL))  # the ones the estimator uses
N_JOINTS = len(JOINT_NAMES)
# DiagnosticStatus levels (diagnostic_msgs), written here so the core decides them without importing ROS


class Mode(str, Enum):
    WAITING = "waiting"  # no measurement accepted yet
    TRACKING = "tracking"  # the law acts
    HOLDING = "holding safe"  # estimate not trusted (yet): the safe c_c
    FAULT = "encoder fault"  # an encoder's data is inconsistent: the safe c_c
    STALE = "stale"  # measurements stopped: the safe c_c


DRIVER_GAIN_DEADBAND = 0.8  # a driver-gain warning clears once the estimate is back within this share of the tolerance
LEVELS = {Mode.WAITING: levels.WARN, Mode.TRACKING: levels.OK, Mode.HOLDING: levels.WARN, Mode.FAULT: levels.ERROR,
          Mode.STALE: levels.STALE}


class ControllerOutput(NamedTuple):
    """One answer of the controller (immutable: a named tuple, built once per measurement)."""

    coupling_cc: float  # [N m s]
    estimate: Estimate
    accepted: bool  # False: the measurement was rejected (and the held or safe command answered)
    diagnostics: dict  # flat, for /diagnostics


@dataclass
class Counters:
    measurements: int = 0
    rejected_measurements: int = 0
    rejected_cc_applied: int = 0
    cc_applied_missing: int = 0  # measurements without a reported cc_applied (own command used)
    resets: int = 0
    outliers: int = 0  # encoder samples judged implausible and kept out of the estimate
    faults: int = 0


class Controller:
    """The controller's pure core; see the module docstring."""

    def __init__(self, config: ControllerConfig, plan_model=None, plan_executor=None, plan_wait: bool = True):
        """``plan_model``: the controller's model of the device, for the predictive mode (None: the law alone);
        ``plan_executor``: where its choices are evaluated (``predict.Planner``; None: at once, in the measurement
        call); ``plan_wait``: a choice whose evaluation is not done when it is to take effect is waited for (the
        commands then do not depend on the evaluation's speed: batch runs and sim-time nodes), else it takes
        effect when done, counted late (a rig: the measurement path never waits)."""
        self.config = config
        # the predictive mode's planner (control/predict.py), given the controller's model of the device
        self.planner = None
        self.plan_wait = bool(plan_wait)
        if plan_model is not None:
            from gyropto_ros.control.predict import Planner

            self.planner = Planner(plan_model, executor=plan_executor)
        self.estimator = SlipEstimator(config, compiled=plan_model is not None)  # numba is there for the mode
        self.law = CouplingLaw(config)
        self.watchdog = Watchdog(config)
        self.counters = Counters()
        self.command = config.coupling_cc_safe
        self.driver_gain_warned = False  # the driver-gain warning's latch (``_update_driver_gain_warning``)
        self.last_stamp: float | None = None
        self.last_arrival: float | None = None  # of the last accepted measurement
        self.last_command_time: float | None = None  # arrival clock of the last command output
        self.last_reset_reason = ""
        self.last_reject_reason = ""
        self.cc_applied_source = "none yet"
        self.mode = Mode.WAITING
        self.why = "no measurement yet"
        # encoder health (control/health.py)
        floor = config.outlier_counts * 2.0 * math.pi / config.counts_per_rev
        self.checks = [EncoderCheck(config.max_acceleration, floor) for _ in ENCODERS]
        self.outliers = [deque(maxlen=int(config.fault_window)) for _ in ENCODERS]
        self.fault: str = ""  # the fault's description, "" when none
        self.last_outlier = ""
        self.consistent_run = 0  # consecutive consistent samples during a fault
        self.faulty: set[int] = set()  # indices (ENCODERS) of the encoders at fault
        self.travel = [0.0] * len(ENCODERS)  # [rad] net turn of each encoder over the consistent run
        self.last_angle: list[float | None] = [None] * len(ENCODERS)

    # -- configuration -------------------------------------------------------------------------------
    def reconfigure(self, config: ControllerConfig) -> None:
        """New gains/limits at run time; the estimator state and the command are kept (command re-clamped)."""
        self.config = config
        self.estimator.configure(config)
        self.law.config = config
        self.watchdog.config = config
        self.command = min(max(self.command, config.coupling_cc_min), config.coupling_cc_max)

    @property
    def safe_cc(self) -> float:
        return self.config.coupling_cc_safe

    @property
    def stale(self) -> bool:
        return self.watchdog.state == STALE

    # -- the measurement path ------------------------------------------------------------------------
    def on_measurement(self, stamp: float, positions: Sequence[float], cc_applied: float | None = None,
                       arrival: float | None = None) -> ControllerOutput:
        """One measurement → one command (see the module docstring)."""
        c = self.config
        self.counters.measurements += 1
        problem = _check(stamp, positions)
        if arrival is None:
            arrival = float(stamp) if _finite(stamp) else None
        if problem is None:
            stamp = float(stamp)
            verdict = judge_stamp(self.last_stamp, self.last_arrival, stamp, float(arrival), c)
            if verdict is not None and verdict[0] in DROPPED:
                problem = verdict[1]
        if problem is not None:
            return self._reject(problem, arrival)
        arrival = float(arrival)
        spin_axis, flywheel = float(positions[SPIN_AXIS_INDEX]), float(positions[FLYWHEEL_INDEX])
        applied = self._applied(cc_applied)

        note = ""
        if verdict is not None:  # back, forward, clock step: restart from this sample
            self._reset(verdict[1])
            note = verdict[1]
        use = (self.checks[0].check(stamp, spin_axis), self.checks[1].check(stamp, flywheel))
        why = self.estimator.step(stamp, spin_axis, flywheel, applied, use)
        if why and why not in ("initialised", "waiting for plausible encoder samples"):
            self._reset(why, estimator=False)
            note = why
        note = self._encoder_health(use, stamp, (spin_axis, flywheel)) or note
        self.last_stamp, self.last_arrival = stamp, arrival
        if self.watchdog.feed(arrival):
            note = "measurements resumed" + (f"; {note}" if note else "")
        estimate = self.estimator.estimate()
        self.law.observe_float(stamp, positions[0], positions[1], positions[2])  # float_pitch, float_yaw, ring
        if use[0] and use[1] and not why:
            self.law.observe_plant(stamp, positions, applied)
        else:
            self.law.break_plant_streams()
        target = self.law.target(stamp, estimate)
        trusted = self._trusted(estimate)
        if self.planner is not None:
            target = self._plan(stamp, positions, target, trusted)
        if trusted:
            self.command = self.law.limit(self.command, target, self._rate_window(arrival))
            self.mode = Mode.TRACKING if self.law.state.terms.get("trusted") else Mode.HOLDING
            if self.mode is Mode.HOLDING:
                self.why = "law holds the safe c_c (flywheel below law_min_speed or estimate too uncertain)"
        else:
            self.command = c.coupling_cc_safe
        self.last_command_time = arrival
        return self._output(True, note, estimate, target)

    def on_wave_sample(self, stamp: float, eta: float) -> bool:
        """One elevation sample of the wave preview [s, m] (kept only with a planner); False when refused."""
        return self.planner.preview.add(float(stamp), float(eta)) if self.planner is not None else False

    def _plan(self, stamp: float, positions, target: float, trusted: bool) -> float:
        """The predictive mode's choice in place of the law's ``target`` while it has one (module docstring of
        ``predict``); the law's target otherwise."""
        c, planner = self.config, self.planner
        planner.observe(stamp, positions)
        terms = self.law.state.terms
        if c.law_plan_every == 0.0 or not trusted or terms.get("trusted") is not True:
            planner.drop()
        else:
            started = time.perf_counter()
            if planner.due(stamp) and planner.idle():
                held = target if planner.choice is None else self._clamp(planner.choice.coupling_cc)
                request = planner.request(stamp, self.command, held, self.law.plant(), c.law_plan_every,
                                          c.law_plan_horizon, c.law_plan_slack, c.coupling_cc_rate_max,
                                          c.law_plan_delay, c.law_plan_peak_frequency,
                                          identify_float=(c.law_identify_float_window, c.law_identify_memory,
                                                          c.law_identify_min_time, self._float_fit(),
                                                          c.law_identify_rate_span, c.law_identify_rate_method),
                                          spread=c.law_plan_ensemble_spread,
                                          gain_reader=(c.law_driver_gain_span, self.law.reader_flywheel())
                                          if c.law_driver_gain_span > 0 else None)
                if request is None:
                    planner.drop()  # no preview (or no state yet): the law's own target
                else:
                    planner.submit(request)
            planner.poll(stamp, self.plan_wait, give_up=c.law_plan_every)  # a choice that never comes is dropped
            # a choice evaluated (or waited for) in this call holds it, ~0.1 s of wall time, while the measurements
            # queue: the watchdog does not count the controller's own work as their silence (on a wall clock it
            # would go stale at once)
            self.watchdog.credit(time.perf_counter() - started)
        choice = planner.choice
        terms["plan"] = float("nan") if choice is None else choice.coupling_cc
        terms["plan_late"] = planner.late
        terms["plan_failures"] = planner.failures
        terms["plan_last_failure"] = planner.last_failure
        terms["plan_float_failures"] = planner.float_failures
        terms["plan_float_last_failure"] = planner.last_float_failure
        terms["plan_driver_gain_estimate"] = planner.driver_gain
        self._update_driver_gain_warning(planner.driver_gain)
        if choice is None:
            return target
        terms["plan_omega0"] = choice.omega0
        terms["plan_float_inertia"] = choice.plant[2]
        terms["plan_driver_gain"] = choice.plant[3]
        return self._clamp(choice.coupling_cc)

    def _float_fit(self) -> str:
        """The float's fit for the next choice: the configuration's, where ``joint_driver_warned`` and
        ``reader_driver_warned`` are J1 alone, and while the driver-gain warning holds ``joint_driver`` (the
        control's joint J1) and ``reader_driver`` (the reader's joint J1), each with the driver's gain in the
        model; ``reader_driver_strong`` is J1 alone, and ``reader_driver`` while the warning holds with the gain
        read above 1 (a driver that brakes the ring harder than commanded)."""
        fit = self.config.law_identify_float_fit
        if fit.endswith("_driver_warned"):
            return fit.removesuffix("_warned") if self.driver_gain_warned else "inertia"
        if fit.endswith("_driver_strong"):
            strong = self.driver_gain_warned and self.planner.driver_gain > 1.0
            return fit.removesuffix("_strong") if strong else "inertia"
        return fit

    def _clamp(self, cc: float) -> float:
        return min(max(cc, self.config.coupling_cc_min), self.config.coupling_cc_max)

    def on_timer(self, now: float) -> ControllerOutput | None:
        """Watchdog tick at ``now`` [s] (arrival clock). Returns the safe-c_c output when the measurements
        have just become stale, else None."""
        if self.watchdog.check(now):
            self.command = self.config.coupling_cc_safe
            self.last_command_time = now
            self.mode = Mode.STALE
            self.why = f"no measurement for > {self.config.watchdog_timeout:g} s"
            return self._output(False, self.why)
        return None

    def hold_safe(self, now: float | None, why: str) -> float:
        """Command the safe c_c now (deactivation, exit): the law restarts from it, under the rate limit, when
        measurements are answered again. Returns the command [N m s]."""
        self.command = self.config.coupling_cc_safe
        self.law.reset()
        self.mode, self.why = Mode.HOLDING, why
        if now is not None:
            self.last_command_time = now
        return self.command

    def diagnostics(self) -> tuple[int, str, dict]:
        """(level, message, values) of the controller's DiagnosticStatus now; the message names the mode, the
        reason and the command actually sent."""
        out = self._output(True, "")
        return self._level(), self._message(), out.diagnostics

    # -- pieces --------------------------------------------------------------------------------------
    def _reject(self, problem: str, arrival: float | None) -> ControllerOutput:
        self.counters.rejected_measurements += 1
        self.last_reject_reason = problem
        if (arrival is not None and self.watchdog.last is not None and math.isfinite(arrival)
                and arrival - self.watchdog.last > self.config.watchdog_timeout):
            self.watchdog.check(arrival)  # stale: the answer is the safe c_c
            self.command = self.config.coupling_cc_safe
            self.mode = Mode.STALE
            self.why = f"only rejected measurements for > {self.config.watchdog_timeout:g} s ({problem})"
        if arrival is not None and math.isfinite(arrival):
            self.last_command_time = arrival
        return self._output(False, f"measurement rejected: {problem}")

    def _applied(self, cc_applied: float | None) -> float:
        """The c_c applied over the last interval: reported, or the last command."""
        if cc_applied is None:
            self.counters.cc_applied_missing += 1
            self.cc_applied_source = "own command (not reported)"
            return self.command
        try:
            applied = float(cc_applied)
        except (TypeError, ValueError):
            applied = float("nan")
        if not (math.isfinite(applied) and 0.0 <= applied <= 10.0 * self.config.coupling_cc_max):
            self.counters.rejected_cc_applied += 1
            self.cc_applied_source = f"own command (reported {cc_applied!r} rejected)"
            return self.command
        self.cc_applied_source = "reported"
        return applied

    def _encoder_health(self, use: tuple[bool, bool], stamp: float, angles: tuple[float, float]) -> str:
        """Count each encoder's outliers; ``fault_outliers`` within ``fault_window`` samples make a fault (the
        estimator restarts). The fault holds until ``fault_recovery_samples`` consecutive samples are plausible
        with the flywheel's innovation below ``recovery_sigma``, and until each faulty encoder has turned by
        more than ``fault_recovery_counts`` over that run: a frozen count is plausible sample after sample,
        and while the coupling is weak the flywheel's model cannot tell a stopped spin axis from a turning
        one. Returns the text of a fault that starts or ends, else ""."""
        c = self.config
        started = ""
        for i, (_, name) in enumerate(ENCODERS):
            window = self.outliers[i]
            window.append(not use[i])
            if not use[i]:
                self.counters.outliers += 1
                self.last_outlier = (f"{name} at {stamp:.6f} s: implied acceleration "
                                     f"{self.checks[i].acceleration:.3g} rad/s²")
            if sum(window) >= c.fault_outliers:
                self.faulty.add(i)
                a = self.checks[i].acceleration
                started = started or (f"encoder fault on {name}: {sum(window)} implausible samples in the last "
                                      f"{len(window)} (implied acceleration {a:.3g} rad/s²): stuck, jumping or "
                                      "noisy encoder")
        if started:
            if not self.fault:
                self.counters.faults += 1
            self.fault = started
            self._restart_recovery()
            for window in self.outliers:
                window.clear()
            self._reset(started, checks=False)  # re-lock the estimate onto the data
            return started
        if self.fault:
            z_fly = self.estimator.innovation_sigma[1]
            consistent = all(use) and self.estimator.initialised and math.isfinite(z_fly) and z_fly < c.recovery_sigma
            if not consistent:
                self._restart_recovery()
                return ""
            self.consistent_run += 1
            for i in self.faulty:
                if self.last_angle[i] is not None:
                    self.travel[i] += wrap_angle(angles[i] - self.last_angle[i])
                self.last_angle[i] = angles[i]
            if self.consistent_run >= c.fault_recovery_samples and self._turned() is None:
                ended = f"encoder data consistent again ({self.fault})"
                self.fault = ""
                self.faulty.clear()
                return ended
        return ""

    def _restart_recovery(self) -> None:
        self.consistent_run = 0
        self.travel = [0.0] * len(ENCODERS)
        self.last_angle = [None] * len(ENCODERS)

    def _turned(self) -> str | None:
        """None when every faulty encoder has turned by more than ``fault_recovery_counts`` over the consistent
        run, else what is missing."""
        need = self.config.fault_recovery_counts * 2.0 * math.pi / self.config.counts_per_rev
        short = [f"{ENCODERS[i][1]} turned {abs(self.travel[i]) / need * self.config.fault_recovery_counts:.1f} "
                 f"of {self.config.fault_recovery_counts:g} counts" for i in sorted(self.faulty)
                 if abs(self.travel[i]) <= need]
        return "; ".join(short) or None

    def _trusted(self, estimate: Estimate) -> bool:
        c = self.config
        if self.fault:
            self.mode, self.why = Mode.FAULT, self.fault
            return False
        if not (math.isfinite(estimate.slip_variance) and estimate.slip_std <= c.law_slip_std_max):
            self.mode = Mode.HOLDING
            self.why = ("estimate not trusted yet: slip σ "
                        f"{estimate.slip_std:.3g} rad/s > law_slip_std_max {c.law_slip_std_max:g}"
                        + (f" (restarted: {self.last_reset_reason})" if self.last_reset_reason else ""))
            return False
        return True

    def _rate_window(self, now: float) -> float:
        """Seconds of rate allowance for this command: the arrival time since the last command, at most
        ``watchdog_timeout`` (a silence never licenses a jump)."""
        if self.last_command_time is None:
            return 0.0
        return min(max(now - self.last_command_time, 0.0), self.config.watchdog_timeout)

    def _reset(self, reason: str, estimator: bool = True, checks: bool = True) -> None:
        """Restart the estimate (and the law's filters) from the next sample. ``checks`` False keeps the
        encoders' last good samples, against which a faulty encoder stays implausible."""
        if estimator:
            self.estimator.reset()
        if checks:
            for check in self.checks:
                check.reset()
        self.law.reset()
        if self.planner is not None:
            self.planner.reset()
        self.counters.resets += 1
        self.last_reset_reason = reason

    def _level(self) -> int:
        if self.mode is Mode.TRACKING and self._driver_gain_off() is not None:
            return levels.WARN
        return LEVELS[self.mode]

    def _update_driver_gain_warning(self, gain: float) -> None:
        """The latch of the driver-gain warning, at each measurement the planner sees: set when the estimate is off 1
        by more than ``law_driver_gain_tolerance``, cleared when it is back within ``DRIVER_GAIN_DEADBAND`` × the
        tolerance (an estimate near the tolerance does not make the warning come and go with each choice), and
        clear without an estimate or with the tolerance 0."""
        tolerance = self.config.law_driver_gain_tolerance
        off = abs(gain - 1.0) if math.isfinite(gain) else 0.0
        limit = DRIVER_GAIN_DEADBAND * tolerance if self.driver_gain_warned else tolerance
        self.driver_gain_warned = tolerance > 0.0 and off > limit

    def _driver_gain_off(self) -> float | None:
        """The coupling driver's gain estimate while its warning holds (a driver that applies another c_c than
        commanded), else None."""
        if not (self.driver_gain_warned and self.config.law_driver_gain_tolerance > 0.0):
            return None
        return self.law.state.terms.get("plan_driver_gain_estimate", math.nan)

    def _message(self) -> str:
        cc = f"c_c {self.command:.4g} N m s"
        if self.mode is Mode.TRACKING:
            gain = self._driver_gain_off()
            if gain is not None:
                tolerance = self.config.law_driver_gain_tolerance
                return (f"tracking: {cc}; the coupling driver's gain reads {gain:.3g} (the float's Jp against the "
                        f"flywheel's; warned beyond 1 ± {tolerance:g}, cleared within 1 ± "
                        f"{DRIVER_GAIN_DEADBAND * tolerance:.3g}): check the driver's calibration")
            return f"tracking: {cc}"
        if self.mode is Mode.WAITING:
            return f"waiting for measurements: safe {cc}"
        return f"{self.mode.value}: {self.why}: safe {cc}" if self.command == self.safe_cc else \
            f"{self.mode.value}: {self.why}: {cc}"

    def _output(self, accepted: bool, note: str, estimate: Estimate | None = None,
                target: float | None = None) -> ControllerOutput:
        est = estimate if estimate is not None else self.estimator.estimate()
        k = self.counters
        diag = {
            "mode": self.mode.value,
            "level": self._level(),
            "message": self._message(),
            "watchdog": self.watchdog.state,
            "note": note,
            "coupling_cc": self.command,
            "target": self.command if target is None else target,
            "measurements": k.measurements,
            "rejected_measurements": k.rejected_measurements,
            "last_reject_reason": self.last_reject_reason,
            "rejected_cc_applied": k.rejected_cc_applied,
            "cc_applied_source": self.cc_applied_source,
            "resets": k.resets,
            "last_reset_reason": self.last_reset_reason,
            "stale_events": self.watchdog.stale_events,
            "outliers": k.outliers,
            "last_outlier": self.last_outlier,
            "faults": k.faults,
            "fault": self.fault,
            "fault_recovery": (f"{self.consistent_run} of {self.config.fault_recovery_samples:g} consistent samples; "
                               f"{self._turned() or 'turned enough'}") if self.fault else "",
            "nis": self.estimator.nis,
            "innovation_spin_axis_sigma": self.estimator.innovation_sigma[0],
            "innovation_flywheel_sigma": self.estimator.innovation_sigma[1],
            "spin_axis_noise_scale": self.estimator.adaptation[0],
            "slip": est.slip,
            "slip_std": est.slip_std if math.isfinite(est.slip_variance) else float("nan"),
        }
        for key, value in self.law.state.terms.items():
            if key != "trusted":
                diag[f"law_{key}"] = value
        return ControllerOutput(self.command, est, accepted, diag)


def _finite(value) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def _check(stamp, positions) -> str | None:
    """Why the measurement cannot be used at all (bad stamp, missing or bad encoder angle), or None."""
    try:
        if not math.isfinite(float(stamp)):
            return f"stamp {stamp!r} is not finite"
        if len(positions) < N_JOINTS:
            return f"{len(positions)} positions, {N_JOINTS} expected"
        for index, name in ENCODERS:
            value = float(positions[index])
            if not (math.isfinite(value) and abs(value) <= MAX_ABS_ANGLE):
                return f"{name} angle {value!r} is NaN/Inf, absurd or missing"
    except (TypeError, ValueError):
        return "malformed measurement"
    return None
