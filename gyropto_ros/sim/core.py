"""The simulator node's logic without ROS: ``SimCore`` holds the model, its state and time, the η stream
(``sim.elevation``), the coupling's hardware range, the sensor model and the bookkeeping of waits, and
decides its own diagnostics. ``gyropto_ros.sim_node`` is a thin shell around it; docs/simulator.md.

Time ``t`` is simulation time [s] from 0; the control period is ``T = 1 / control_rate``. In lockstep the
node measures wall time and calls ``note_*``: the waves must cover ``[t, t + T + preview]`` before a period
is integrated, and a command must answer each published sample.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from gyropto_ros.config import check_range
from gyropto_ros.levels import ERROR, OK, WARN
from gyropto_ros.model.excitation import TabulatedExcitation
from gyropto_ros.model.sensors import SensorModel
from gyropto_ros.model.validity import float_motion
from gyropto_ros.sim.config import PARAMETERS, SimConfig
from gyropto_ros.sim.elevation import WaveStream

LATENESS_WINDOW = 60.0  # s of periods over which the real-time lateness quantiles are reported
MOTION_SAMPLES = 120  # diagnostics updates over which the float's motion statistics are taken



class CouplingLimiter:
    """Commands → the c_c applied [N m s]: clamped to [cc_min, cc_max]; non-finite commands rejected (the
    last applied value held)."""

    def __init__(self, cc_min: float, cc_max: float, cc_initial: float):
        check_range("coupling_cc_initial", cc_initial, PARAMETERS, ge=cc_min, le=cc_max)
        self.cc_min, self.cc_max = float(cc_min), float(cc_max)
        self.applied = float(cc_initial)
        self.last_command: float | None = None
        self.received = 0
        self.rejected = 0
        self.clamped = 0

    def command(self, value: float) -> bool:
        """Apply a command; False if it was rejected (non-finite). Clamps are counted."""
        self.received += 1
        if not math.isfinite(value):
            self.rejected += 1
            return False
        self.last_command = float(value)
        applied = min(max(float(value), self.cc_min), self.cc_max)
        if applied != value:
            self.clamped += 1
        self.applied = applied
        return True


@dataclass(frozen=True)
class SimSample:
    """What the node publishes at one control instant. Joint arrays in contract order (φ1, φ3, ψ, θ, ϑ).

    ``effort`` [N m]: the wave excitation moments M1, M3 on the float joints, and on the drive-train joints
    the torque the magnetic coupling and the generator apply to that coordinate (see docs/simulator.md).
    """

    time: float  # s
    positions: np.ndarray  # rad, true
    velocities: np.ndarray  # rad/s, true
    effort: np.ndarray  # N m
    measured_positions: np.ndarray  # rad, quantised + noise
    measured_velocities: np.ndarray  # rad/s, + noise
    generator_power: float  # W
    coupling_cc: float  # N m s, applied over the period that ends at ``time`` (at t = 0: the initial c_c)
    waves_held: bool  # the excitation at this instant used held η


class SimCore:
    """Model + state + time + η stream + coupling limiter + sensor model + wait bookkeeping.

    ``model`` is a ``GyroptoModel``; ``stepper`` a ``Stepper`` of it; ``converter`` an
    ``ElevationExcitation``; ``x0`` the initial state.
    """

    def __init__(self, config: SimConfig, model, stepper, converter, x0: Sequence[float]):
        self.config = config
        self.model = model
        self.stepper = stepper
        self.period = config.control_period
        self.waves = WaveStream(converter, config.wave_sample_period, config.max_abs_elevation,
                                config.max_wave_lead)
        self.coupling = CouplingLimiter(config.coupling_cc_min, config.coupling_cc_max, config.coupling_cc_initial)
        self.sensors = SensorModel(config.sensor)
        self.x = np.array(x0, dtype=float)
        self.period_index = 0  # t = period_index · T
        self.last_period_cc = self.coupling.applied  # the c_c the last step() integrated with
        self._excitation: TabulatedExcitation | None = None
        self._excitation_held = False
        # lockstep bookkeeping
        self.commands_since_publish = 0
        self.command_timeouts = 0
        self.consecutive_command_timeouts = 0
        self.free_run_entries = 0
        self.wave_stalls = 0
        self.wave_stalled = False
        self.held_periods = 0  # periods integrated with held η
        # real-time bookkeeping
        self.deadline_misses = 0
        # lateness of the last LATENESS_WINDOW s of periods (bounded: its quantile is taken every diagnostics)
        self._lateness: deque[float] = deque(maxlen=max(1, int(LATENESS_WINDOW * config.control_rate)))
        self.lateness_max = 0.0
        # (φ1, φ3, η) taken at each diagnostics update: the float's motion against the model's limits
        self._motion: deque[tuple[float, float, float]] = deque(maxlen=MOTION_SAMPLES)

    # -- time ------------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulation time t [s]."""
        return self.period_index * self.period

    @property
    def finished(self) -> bool:
        d = self.config.duration
        return d > 0 and self.time >= d - 1e-9

    # -- inputs ----------------------------------------------------------------------------------------
    def on_wave_sample(self, stamp: float, eta: float) -> bool:
        ok = self.waves.add(stamp, eta, self.time) is None
        if ok and self.wave_stalled and self.waves.covers(self.time + self.period):
            self.wave_stalled = False
        return ok

    def on_command(self, value: float) -> bool:
        """A ``coupling/cc_command``: clamped or rejected by the limiter; any reply ends a free run."""
        self.commands_since_publish += 1
        self.consecutive_command_timeouts = 0
        return self.coupling.command(value)

    # -- waits (lockstep) ------------------------------------------------------------------------------
    @property
    def waves_started(self) -> bool:
        return self.waves.last_index is not None

    def waves_ready(self) -> bool:
        """η covers the excitation window of the next period ``[t, t + T]`` (preview included)."""
        return self.waves.covers(self.time + self.period)

    @property
    def wait_for_waves(self) -> bool:
        """Lockstep waits for waves unless the stream is stalled (then it runs on held η until it returns)."""
        return not self.wave_stalled

    def note_wave_stall(self) -> None:
        """The waves do not cover the next period (lockstep: not within ``wave_timeout``; real time: not
        now): stalled, the last η is held until the stream covers the period again. Counts stall events."""
        if not self.wave_stalled:
            self.wave_stalls += 1
        self.wave_stalled = True

    @property
    def command_arrived(self) -> bool:
        return self.commands_since_publish > 0

    @property
    def wait_for_command(self) -> bool:
        """Lockstep waits for the reply to each sample unless ``command_timeout = 0`` (open loop) or
        ``command_timeouts_before_free_run`` consecutive timeouts put it into free run."""
        return (self.config.command_timeout > 0
                and self.consecutive_command_timeouts < self.config.command_timeouts_before_free_run)

    def note_command_timeout(self) -> None:
        self.command_timeouts += 1
        self.consecutive_command_timeouts += 1
        if self.consecutive_command_timeouts == self.config.command_timeouts_before_free_run:
            self.free_run_entries += 1

    @property
    def free_running(self) -> bool:
        return self.config.command_timeout > 0 and not self.wait_for_command

    # -- real-time pacing ------------------------------------------------------------------------------
    def note_lateness(self, lateness: float) -> bool:
        """Wall-clock lateness [s] of a sample's publication after its deadline; more than one period late is a
        deadline miss (counted; the loop then catches up without waiting)."""
        self._lateness.append(lateness)
        self.lateness_max = max(self.lateness_max, lateness)
        missed = lateness > self.period
        if missed:
            self.deadline_misses += 1
        return missed

    def lateness_quantile(self, q: float) -> float:
        """Quantile ``q`` of the lateness [s] over the last ``LATENESS_WINDOW`` s of periods."""
        return float(np.quantile(self._lateness, q)) if self._lateness else 0.0

    def warm_up(self) -> None:
        """One throw-away integration (loads the compiled kernel) so the first period is not late."""
        self.stepper.advance(self.time, self.x.copy(), self.period, self.coupling.applied, None)

    # -- the model -------------------------------------------------------------------------------------
    def _period_excitation(self):
        t = self.time
        ex, held = self.waves.excitation(t, t + self.period)
        self._excitation, self._excitation_held = ex, held
        return ex, held

    def sample(self) -> SimSample:
        """The sample at the current time (the excitation of the coming period is prepared here)."""
        model, x = self.model, self.x
        ex, held = self._period_excitation()
        m1, m3 = ex.moments(self.time)
        positions = model.joint_positions(x)
        velocities = model.joint_velocities(x)
        ring, spin, fly = model.pto_efforts(x, self.coupling.applied)
        effort = np.array([float(m1), float(m3), ring, spin, fly])
        mp, mv = self.sensors.measure(positions, velocities)
        self.commands_since_publish = 0
        return SimSample(self.time, positions, velocities, effort, mp, mv, float(model.generator_power(x)),
                         self.last_period_cc, held)

    def step(self) -> None:
        """Integrate one control period at the applied c_c (the excitation prepared by ``sample``)."""
        ex, held = self._excitation, self._excitation_held
        if ex is None:
            ex, held = self._period_excitation()
        if held:
            self.held_periods += 1
        self.last_period_cc = self.coupling.applied
        self.x = self.stepper.advance(self.time, self.x, self.period, self.last_period_cc, ex)
        self._excitation = None
        self.period_index += 1
        if not np.all(np.isfinite(self.x)):
            raise FloatingPointError(f"the model state is not finite at t = {self.time:.3f} s: {self.x.tolist()}")

    # -- diagnostics -----------------------------------------------------------------------------------
    def diagnostics(self) -> tuple[int, str, dict[str, Any]]:
        """(level, message, values) of the simulator's DiagnosticStatus."""
        w, c = self.waves, self.coupling
        values = {
            "mode": self.config.mode,
            "sim_time": f"{self.time:.3f}",
            "periods": self.period_index,
            "control_rate": self.config.control_rate,
            "dof": self.config.dof,
            "coupling_cc_applied": c.applied,
            "commands_received": c.received,
            "commands_rejected": c.rejected,
            "commands_clamped": c.clamped,
            "command_timeouts": self.command_timeouts,
            "consecutive_command_timeouts": self.consecutive_command_timeouts,
            "free_running": self.free_running,
            "wave_samples_received": w.received,
            "wave_samples_rejected": w.rejected,
            "wave_rejected_non_finite": w.rejected_non_finite,
            "wave_rejected_absurd": w.rejected_absurd,
            "wave_rejected_off_grid": w.rejected_off_grid,
            "wave_rejected_late": w.rejected_late,
            "wave_rejected_ahead": w.rejected_ahead,
            "wave_duplicates": w.duplicates,
            "wave_first_stamp": "none" if w.first_index is None else f"{w.first_index * w.dt:.3f}",
            "wave_gap_samples": w.gap_samples,
            "wave_last_stamp": "none" if w.last_stamp is None else f"{w.last_stamp:.3f}",
            "wave_stalls": self.wave_stalls,
            "wave_stalled": self.wave_stalled,
            "held_periods": self.held_periods,
        }
        if self.config.mode == "real_time":
            values.update({
                "deadline_misses": self.deadline_misses,
                "lateness_p99_ms": f"{1e3 * self.lateness_quantile(0.99):.3f}",  # over the last 60 s
                "lateness_max_ms": f"{1e3 * self.lateness_max:.3f}",
            })
        problems = []
        level = OK
        motion = self._float_motion()
        if motion is not None:
            values.update({
                "float_pitch_significant_deg": f"{math.degrees(motion.pitch_significant):.1f}",
                "float_yaw_significant_deg": f"{math.degrees(motion.yaw_significant):.1f}",
                "float_heave_significant": f"{motion.heave_significant:.3f}",
                "float_draft_change_significant": f"{motion.draft_significant:.3f}",
                "model_valid": motion.valid,
            })
            if not motion.valid:
                level = WARN
                problems.append("outside the model's assumptions: " + "; ".join(motion.problems()))
        if not self.waves_started:
            level, problems = WARN, ["waiting for wave/elevation"]
        if self.wave_stalled:
            level = ERROR
            problems.append("wave stream stalled: holding the last sample")
        if self.free_running:
            level = max(level, WARN)
            problems.append("no commands: running at the held c_c")
        for count, what in ((w.rejected, "wave samples rejected"), (c.rejected, "commands rejected"),
                            (c.clamped, "commands clamped"), (self.command_timeouts, "command timeouts"),
                            (self.deadline_misses, "deadline misses")):
            if count:
                level = max(level, WARN)
                problems.append(f"{count} {what}")
        return level, "; ".join(problems) if problems else "running", values

    def _float_motion(self):
        """The float's motion over the last ``MOTION_SAMPLES`` diagnostics updates (this one sampled now; None
        until there are 10 samples): ``model.validity.float_motion`` of the pitch, yaw and η sampled."""
        if self.waves_started and self.time > 0:
            positions = self.model.joint_positions(self.x)
            self._motion.append((float(positions[0]), float(positions[1]), self.waves.elevation(self.time)))
        if len(self._motion) < 10:
            return None
        pitch, yaw, eta = np.array(self._motion).T
        device = self.model.device
        return float_motion(pitch, yaw, eta, device.lever_length, 0.5 * device.float_diameter)


def build_core(config: SimConfig, hydro=None, converter=None) -> SimCore:
    """The core of ``config``: the plant of ``config.device_file`` (``model.build_plant``; ``hydro`` replaces
    its hydrodynamics), a Stepper, an ``ElevationExcitation`` (or ``converter``, one with its interface) and
    the start of ``initial_ring`` / ``initial_ring_speed``."""
    from gyropto_ros.model import ElevationExcitation, Stepper, build_plant

    plant = build_plant(config.device_file, config.dof, hydro)
    stepper = Stepper(plant.model, config.control_period / config.substeps)
    if converter is None:
        converter = ElevationExcitation(plant.hydro, config.wave_sample_period)
    x0 = plant.model.initial_state(ring=config.initial_ring, ring_speed=config.initial_ring_speed)
    return SimCore(config, plant.model, stepper, converter, x0)
