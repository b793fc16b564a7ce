"""``Controller``: estimator + law + watchdog behind one pure method, called by the node and the batch twin.

    out = Controller(config).on_measurement(stamp, positions, cc_applied)
    out.coupling_cc      # the command [N m s]
    out.estimate         # speeds, slip and variances (estimator.Estimate)
    out.diagnostics      # flat dict for /diagnostics

``positions`` are the encoder angles [rad] in contract joint order (float_pitch, float_yaw, ring, spin_axis,
flywheel); the estimator uses spin_axis and flywheel. ``cc_applied`` is the c_c the hardware applied
over the interval that ends at ``stamp`` [N m s]. Rules (DESIGN "Safety and bad input"):

- a stamp or angle that is NaN/Inf or beyond ``MAX_ABS_ANGLE`` → the measurement is rejected and counted,
  the last command is held; a bad ``cc_applied`` → the last command stands in for it, counted; a
  ``cc_applied`` within ``CC_APPLIED_MATCH`` of the last command, or equal to one of the last
  ``CC_APPLIED_HISTORY`` commands, is taken as the last command (the report races the measurement on its own
  topic and arrives up to several periods late; a clamping or overriding rig differs and is believed);
- a time jump (stamp back, or forward by more than ``time_jump_forward``) → estimator and law filters
  re-initialised from this measurement, counted;
- the command is always within [coupling_cc_min, coupling_cc_max] and moves by at most
  ``coupling_cc_rate_max · min(dt, watchdog_timeout)`` per measurement (a gap never licenses a jump);
- ``on_timer(now)`` runs the watchdog: stale → the safe c_c at once; when data returns the law takes
  over from the safe value under the rate limit.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Sequence

from gyropto_ros.control.config import ControllerConfig
from gyropto_ros.control.estimator import Estimate, SlipEstimator
from gyropto_ros.control.law import CouplingLaw
from gyropto_ros.control.watchdog import STALE, Watchdog, time_jump

CC_APPLIED_MATCH = 1.0e-3  # [N m s] a cc_applied this close to the last command is taken as that command
CC_APPLIED_HISTORY = 64  # commands (0.32 s at 200 Hz): a cc_applied equal to one of them is a late echo
MAX_ABS_ANGLE = 1.0e9  # [rad] sanity bound on encoder angles (163 days at 70 rad/s of an unwrapped count)
SPIN_AXIS_INDEX, FLYWHEEL_INDEX = 3, 4  # in contract joint order
N_JOINTS = 5


@dataclass(frozen=True)
class ControllerOutput:
    coupling_cc: float  # [N m s]
    estimate: Estimate
    accepted: bool  # False: the measurement was rejected and the last command held
    diagnostics: dict = field(default_factory=dict)


@dataclass
class Counters:
    measurements: int = 0
    rejected_measurements: int = 0
    rejected_cc_applied: int = 0
    resets: int = 0
    stale_events: int = 0


class Controller:
    """The controller's pure core; see the module docstring."""

    def __init__(self, config: ControllerConfig):
        self.config = config
        self.estimator = SlipEstimator(config)
        self.law = CouplingLaw(config)
        self.watchdog = Watchdog(config)
        self.counters = Counters()
        self.command = config.coupling_cc_safe
        self.recent_commands: deque[float] = deque([self.command], maxlen=CC_APPLIED_HISTORY)
        self.last_stamp: float | None = None
        self.last_reset_reason = ""
        self.mode = "waiting"

    # -- configuration -------------------------------------------------------------------------------
    def reconfigure(self, config: ControllerConfig) -> None:
        """New gains/limits at run time; the estimator state and the command are kept (command re-clamped)."""
        self.config = config
        self.estimator.configure(config)
        self.law.config = config
        self.watchdog.config = config
        self.command = min(max(self.command, config.coupling_cc_min), config.coupling_cc_max)
        self.recent_commands.append(self.command)

    @property
    def safe_cc(self) -> float:
        return self.config.coupling_cc_safe

    # -- the measurement path ------------------------------------------------------------------------
    def on_measurement(self, stamp: float, positions: Sequence[float], cc_applied: float,
                       arrival: float | None = None) -> ControllerOutput:
        """One measurement → one command. ``arrival`` [s] is the caller's clock at reception (the watchdog's
        time base); it defaults to ``stamp``."""
        c = self.config
        self.counters.measurements += 1
        try:
            stamp = float(stamp)
            spin_axis = float(positions[SPIN_AXIS_INDEX])
            flywheel = float(positions[FLYWHEEL_INDEX])
            good = len(positions) >= N_JOINTS and all(
                math.isfinite(v) and abs(v) <= MAX_ABS_ANGLE for v in (stamp, spin_axis, flywheel))
        except (TypeError, ValueError, IndexError):
            good = False
        if not good:
            self.counters.rejected_measurements += 1
            self.mode = "rejected"
            return self._output(False, "measurement rejected (NaN/Inf, absurd or malformed)")
        try:
            applied = float(cc_applied)
        except (TypeError, ValueError):
            applied = float("nan")
        if not (math.isfinite(applied) and 0.0 <= applied <= 10.0 * c.coupling_cc_max):
            self.counters.rejected_cc_applied += 1
            applied = self.command
        elif abs(applied - self.command) <= CC_APPLIED_MATCH or applied in self.recent_commands:
            # cc_applied and joint_states are separate topics: the report may be that of a sample several
            # periods before (measured: up to 6 in lockstep). Close to the last command, or exactly one of the
            # recent ones, it says the hardware follows the commands: the last command is what it applied over
            # the last period. This keeps replies independent of the race (repeat runs bit for bit).
            applied = self.command

        note = ""
        jump = time_jump(self.last_stamp, stamp, c)
        if jump:
            self._reset(jump)
            note = jump
        dt_rate = 0.0 if self.last_stamp is None or jump else min(stamp - self.last_stamp, c.watchdog_timeout)
        why = self.estimator.step(stamp, spin_axis, flywheel, applied)
        if why and why != "initialised":
            self.law.reset()
            self.counters.resets += 1
            self.last_reset_reason = why
            note = why
        self.last_stamp = stamp
        if self.watchdog.feed(stamp if arrival is None else float(arrival)):
            note = note or "measurements resumed"
        estimate = self.estimator.estimate()
        target = self.law.target(stamp, estimate)
        self.command = self.law.limit(self.command, target, dt_rate)
        self.recent_commands.append(self.command)
        self.mode = "tracking" if self.law.state.terms.get("trusted") else "holding safe (estimate not trusted)"
        return self._output(True, note, estimate, target)

    def on_timer(self, now: float) -> ControllerOutput | None:
        """Watchdog tick at ``now`` [s] (arrival clock). Returns the safe-c_c output when the measurements
        have just become stale, else None."""
        if self.watchdog.check(now):
            self.counters.stale_events += 1
            self.command = self.config.coupling_cc_safe
            self.recent_commands.append(self.command)
            self.mode = "stale"
            return self._output(False, f"no measurement for > {self.config.watchdog_timeout} s: safe c_c")
        return None

    @property
    def stale(self) -> bool:
        return self.watchdog.state == STALE

    def _reset(self, reason: str) -> None:
        self.estimator.reset()
        self.law.reset()
        self.counters.resets += 1
        self.last_reset_reason = reason

    def _output(self, accepted: bool, note: str, estimate: Estimate | None = None,
                target: float | None = None) -> ControllerOutput:
        est = estimate if estimate is not None else self.estimator.estimate()
        k = self.counters
        diag = {
            "mode": self.mode,
            "watchdog": self.watchdog.state,
            "note": note,
            "coupling_cc": self.command,
            "target": self.command if target is None else target,
            "measurements": k.measurements,
            "rejected_measurements": k.rejected_measurements,
            "rejected_cc_applied": k.rejected_cc_applied,
            "resets": k.resets,
            "last_reset_reason": self.last_reset_reason,
            "stale_events": k.stale_events,
            "nis": self.estimator.nis,
            "slip": est.slip,
            "slip_std": est.slip_std if math.isfinite(est.slip_variance) else float("nan"),
        }
        for key, value in self.law.state.terms.items():
            if key != "trusted":
                diag[f"law_{key}"] = value
        return ControllerOutput(self.command, est, accepted, diag)
