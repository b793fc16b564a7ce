"""The simulator node's logic without ROS: ``SimCore`` holds the model, its state and time, the η buffer that
feeds the excitation, the coupling's hardware range, input validation and the bookkeeping of waits.

``gyropto_ros.sim_node`` is a thin shell around it (parameters → ``SimConfig`` → ``build_core`` →
subscriptions call ``on_wave_sample`` / ``on_command`` → the loop calls ``step`` and publishes ``SimSample``).
Everything here is plain Python and numpy, so it is tested in plain pytest (``test/test_sim_core.py``).

Conventions:

- Time ``t`` is simulation time [s] from 0; the control period is ``T = 1 / control_rate``.
- η samples lie on the grid ``k · dt`` (``dt = 1 / wave_sample_rate``, stamps within ``1e-6 s`` of it).
  The excitation at a grid point needs η over ``[t − history, t + preview]`` (``ElevationExcitation``);
  grid points before the first sample read η = 0 (still water), gaps inside the stream and time beyond
  the last sample read the last good η ("held", flagged). Between grid points the moments follow the
  cubic Hermite rule of ``TabulatedExcitation`` (central-difference slopes), as a batch table does.
- Bad input is counted, never silent: non-finite or absurd η (``|η| > max_abs_elevation``), samples off
  the grid, late samples (a stamp already passed with another value; the same value again is a harmless
  duplicate, counted apart), stamps more than ``max_wave_lead`` ahead of the clock; non-finite ``c_c``
  commands (the last good one is held); commands outside ``[coupling_cc_min, coupling_cc_max]`` are
  clamped and counted.
- Lockstep waits (the node measures wall time and calls ``note_*``): the waves must cover
  ``[t, t + T + preview]`` before a period is integrated; a command must answer each published sample.
  Policies: docs/simulator.md.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Sequence

import numpy as np

from gyropto_ros.config import ConfigError, check_range, number, ros_parameters
from gyropto_ros.contract import JOINT_NAMES
from gyropto_ros.model.sensors import SensorConfig, SensorModel
from gyropto_ros.model.validity import float_motion
from gyropto_ros.parameters import SIM, by_name, check

MODES = by_name(SIM)["mode"].choices
PARAMETERS = "sim_node parameters"
PARAMETERS_FILE = "sim.yaml"  # in config/: the node's parameters, also its defaults
NODE_KEY = "/**/sim_node"
JOINTS = len(JOINT_NAMES)
GRID_TOLERANCE = 1e-6  # s: how far a stamp may sit from the sample grid
LATENESS_WINDOW = 60.0  # s of periods over which the real-time lateness quantiles are reported
MOTION_SAMPLES = 120  # diagnostics updates over which the float's motion statistics are taken
AHEAD_CHUNK = 64  # grid points of excitation computed ahead per convolution call (when the samples are there)

# diagnostic levels (diagnostic_msgs/DiagnosticStatus values)
OK, WARN, ERROR = 0, 1, 2


# ---- configuration --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SimConfig:
    """The validated parameters of the simulator (docs/interfaces.md, "sim_node"). SI units."""

    mode: str = "lockstep"
    control_rate: float = 200.0  # Hz
    physics_step: float = 1e-3  # s, shortened to divide the control period
    dof: int = 4
    duration: float = 0.0  # s of sim time, 0 = until stopped
    device_file: str = "gyropto.yaml"
    coupling_cc_min: float = 0.0  # N m s
    coupling_cc_max: float = 0.5  # N m s
    coupling_cc_initial: float = 0.052  # N m s
    command_timeout: float = 0.25  # s wall; 0 = never wait (open loop at the held c_c)
    command_timeouts_before_free_run: int = 3
    wave_timeout: float = 2.0  # s wall
    wave_sample_rate: float = 50.0  # Hz
    max_abs_elevation: float = 5.0  # m
    max_wave_lead: float = 60.0  # s: samples further ahead of the sim clock are rejected
    diagnostics_period: float = 1.0  # s wall
    real_time_priority: int = 0  # real_time mode: SCHED_FIFO priority 1–99 of the process, 0 = unchanged
    initial_ring: float = 0.0  # ψ(0) [rad]
    initial_ring_speed: float = 0.0  # ψ̇(0) [rad/s]; the flywheel starts at N ψ̇(0)
    sensor: SensorConfig = field(default_factory=lambda: SensorConfig.ideal(JOINTS))
    source: str = PARAMETERS

    def __post_init__(self):
        """Each value within its schema range (``parameters.SIM``), then the relations between them."""
        src = self.source
        values = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("sensor", "source")}
        values.update(encoder_counts=list(self.sensor.encoder_counts),
                      position_noise=list(self.sensor.position_noise),
                      velocity_noise=list(self.sensor.velocity_noise), sensor_seed=self.sensor.seed)
        for key in ("control_rate", "physics_step", "duration", "coupling_cc_min", "coupling_cc_max",
                    "coupling_cc_initial", "command_timeout", "wave_timeout", "wave_sample_rate",
                    "max_abs_elevation", "max_wave_lead", "diagnostics_period", "initial_ring",
                    "initial_ring_speed"):
            number(values, key, src)  # a finite number
        check(SIM, values, src)
        if not isinstance(self.device_file, str) or not self.device_file:
            raise ConfigError(f"device_file = {self.device_file!r} in {src}: must name a device YAML file")
        check_range("physics_step", self.physics_step, src, le=self.control_period)
        check_range("coupling_cc_max", self.coupling_cc_max, src, gt=self.coupling_cc_min)
        check_range("coupling_cc_initial", self.coupling_cc_initial, src, ge=self.coupling_cc_min,
                    le=self.coupling_cc_max)

    @property
    def control_period(self) -> float:
        """T = 1 / control_rate [s]."""
        return 1.0 / self.control_rate

    @property
    def substeps(self) -> int:
        """Integrator steps per control period (the physics step shortened to divide T, as in ``simulate``)."""
        return max(1, int(math.ceil(self.control_period / self.physics_step - 1e-9)))

    @property
    def wave_sample_period(self) -> float:
        return 1.0 / self.wave_sample_rate

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], source: str = PARAMETERS) -> "SimConfig":
        """From the node's parameter values (names as in docs/interfaces.md); the checks are __post_init__'s
        (ConfigError names the parameter, the value and the range)."""
        check(SIM, values, source)  # the lists' lengths and ranges, before the sensor model takes them
        sensor = SensorConfig(tuple(values["encoder_counts"]), tuple(values["position_noise"]),
                              tuple(values["velocity_noise"]), int(values["sensor_seed"]), source)
        names = [f.name for f in fields(cls) if f.name not in ("sensor", "source")]
        return cls(**{k: values[k] for k in names if k in values}, sensor=sensor, source=source)


# ---- the η stream and the excitation it drives ----------------------------------------------------------
class _GridExcitation:
    """``moments(t)`` between grid moments by the cubic Hermite rule of ``TabulatedExcitation`` (slopes by
    central differences), what the Stepper reads for one period. ``m1``, ``m3`` hold the grid points
    ``j0 − 1 … j1 + 1`` (one beyond each end for the slopes); times must lie in ``[j0·dt, j1·dt]``."""

    __slots__ = ("j0", "dt", "m")

    def __init__(self, j0: int, dt: float, m1, m3):
        self.j0, self.dt = j0, dt
        self.m = np.vstack((m1, m3))

    def moments(self, t):
        t = np.asarray(t, dtype=float)
        n = self.m.shape[1]
        x = t / self.dt - (self.j0 - 1)  # position in grid steps from the first stored point
        i = np.clip(np.floor(x).astype(int), 1, n - 3)
        u = x - i
        m = self.m
        y0, y1 = m[:, i], m[:, i + 1]
        s0, s1 = 0.5 * (m[:, i + 1] - m[:, i - 1]), 0.5 * (m[:, i + 2] - m[:, i])
        u2 = u * u
        u3 = u2 * u
        v = (2 * u3 - 3 * u2 + 1) * y0 + (u3 - 2 * u2 + u) * s0 + (3 * u2 - 2 * u3) * y1 + (u3 - u2) * s1
        return v[0], v[1]


class WaveStream:
    """η samples on the grid ``k · dt`` → excitation moments at the grid points.

    ``converter`` is an ``ElevationExcitation`` (``n_preview``, ``n_history`` samples and
    ``moments_at(buffer, buffer_start, start, stop)``: moments at grid indices start … stop − 1).
    Grid moments computed from real samples only are cached; those that needed held η are recomputed
    when the samples arrive.
    """

    def __init__(self, converter, sample_period: float, max_abs_elevation: float, max_lead: float = math.inf):
        self.converter = converter
        self.dt = float(sample_period)
        self.max_abs_elevation = float(max_abs_elevation)
        self.max_lead = float(max_lead)
        self.n_history = int(converter.n_history)
        self.n_preview = int(converter.n_preview)
        self._eta: list[float] = []  # η at indices _offset, _offset + 1, ... (gaps filled by holds)
        self._offset: int | None = None  # grid index of _eta[0]
        self.first_index: int | None = None  # the first real sample's index
        self._cache_start = 0  # grid index of _m1[0]
        self._m1: list[float] = []
        self._m3: list[float] = []
        self.received = 0
        self.accepted = 0
        self.rejected_non_finite = 0
        self.rejected_absurd = 0
        self.rejected_off_grid = 0
        self.rejected_late = 0
        self.rejected_ahead = 0
        self.duplicates = 0  # samples received again with the same value (not rejections)
        self.gap_samples = 0  # grid points missing inside the stream, filled with the previous η

    # -- input -----------------------------------------------------------------------------------------
    @property
    def rejected(self) -> int:
        return (self.rejected_non_finite + self.rejected_absurd + self.rejected_off_grid + self.rejected_late
                + self.rejected_ahead)

    @property
    def last_index(self) -> int | None:
        return None if self._offset is None else self._offset + len(self._eta) - 1

    @property
    def last_stamp(self) -> float | None:
        i = self.last_index
        return None if i is None else i * self.dt

    def add(self, stamp: float, eta: float, now: float = 0.0) -> str | None:
        """Take one sample at sim time ``now`` [s]; returns why it was rejected (and counts it), or None.
        A stamp more than ``max_lead`` ahead of ``now`` is rejected as "ahead" (e.g. wall-clock stamps)."""
        self.received += 1
        if not (math.isfinite(stamp) and math.isfinite(eta)):
            self.rejected_non_finite += 1
            return "non-finite"
        if abs(eta) > self.max_abs_elevation:
            self.rejected_absurd += 1
            return "absurd"
        if stamp - now > self.max_lead:
            self.rejected_ahead += 1
            return "ahead"
        k = round(stamp / self.dt)
        if abs(stamp - k * self.dt) > GRID_TOLERANCE:
            self.rejected_off_grid += 1
            return "off-grid"
        last = self.last_index
        if last is not None and k <= last:
            if k >= self._offset and self._eta[k - self._offset] == eta:
                self.duplicates += 1  # a re-sent sample (wave_node's missed-start resend): harmless
                return "duplicate"
            self.rejected_late += 1
            return "late"
        if last is None:
            self._offset = k
            self.first_index = k
        else:
            gap = k - last - 1
            if gap:
                self.gap_samples += gap
                self._eta.extend([self._eta[-1]] * gap)
        self._eta.append(float(eta))
        self.accepted += 1
        return None

    def elevation(self, t: float) -> float:
        """η [m] at the grid point nearest ``t`` (0 before the first sample, the last one after it)."""
        k = int(round(t / self.dt))
        return float(self._eta_window(k, k)[0][0])

    # -- coverage --------------------------------------------------------------------------------------
    def needed_index(self, t_end: float) -> int:
        """The last grid index whose η the excitation over ``[.., t_end]`` needs (one grid point beyond the
        interval for the interpolation's slope, then the preview)."""
        return int(math.ceil(t_end / self.dt - 1e-9)) + 1 + self.n_preview

    def covers(self, t_end: float) -> bool:
        last = self.last_index
        return last is not None and last >= self.needed_index(t_end)

    # -- excitation ------------------------------------------------------------------------------------
    def _eta_window(self, i0: int, i1: int) -> tuple[np.ndarray, bool]:
        """η at grid indices i0..i1 (zeros before the first sample, holds after the last); held?"""
        n = i1 - i0 + 1
        out = np.zeros(n)
        if self._offset is None:
            return out, i1 >= 0
        a = max(i0, self._offset)
        b = min(i1, self.last_index)
        if b >= a:
            out[a - i0:b - i0 + 1] = self._eta[a - self._offset:b - self._offset + 1]
        held = i1 > self.last_index
        if held:
            out[max(0, self.last_index + 1 - i0):] = self._eta[-1]
        return out, held

    def _grid_moments(self, j0: int, j1: int) -> tuple[np.ndarray, np.ndarray, bool]:
        """Moments at grid indices j0..j1 from η over [j0 − n_history, j1 + n_preview]."""
        i0, i1 = j0 - self.n_history, j1 + self.n_preview
        eta, held = self._eta_window(i0, i1)
        m1, m3 = self.converter.moments_at(eta, i0, j0, j1 + 1)
        return np.asarray(m1, dtype=float), np.asarray(m3, dtype=float), held

    def excitation(self, t0: float, t1: float) -> tuple[_GridExcitation, bool]:
        """Moments over ``[t0, t1]`` for the Stepper; True if held η (beyond the last sample) was used."""
        j0 = int(math.floor(t0 / self.dt + 1e-9))
        j1 = max(j0 + 1, int(math.ceil(t1 / self.dt - 1e-9)))
        lo, hi = j0 - 1, j1 + 1  # grid points the interpolation reads
        cache_end = self._cache_start + len(self._m1) - 1
        if lo < self._cache_start or lo > cache_end + 1:  # first use, or a jump: restart the cache
            self._cache_start, self._m1, self._m3 = lo, [], []
            cache_end = lo - 1
        a = lo - self._cache_start
        if hi > cache_end:
            # ahead in chunks (one convolution call per chunk, not per grid point) as far as real samples go
            ahead = min(hi + AHEAD_CHUNK, self.last_index - self.n_preview) if self._offset is not None else hi
            m1, m3, held = self._grid_moments(cache_end + 1, max(hi, ahead))
            if held:  # not cached: recomputed once the samples arrive
                out = _GridExcitation(j0, self.dt, np.concatenate((self._m1[a:], m1)),
                                      np.concatenate((self._m3[a:], m3)))
                self._trim(lo)
                return out, True
            self._m1.extend(m1.tolist())
            self._m3.extend(m3.tolist())
        b = hi - self._cache_start + 1
        out = _GridExcitation(j0, self.dt, self._m1[a:b], self._m3[a:b])
        self._trim(lo)
        return out, False

    def _trim(self, j0: int) -> None:
        """Drop cached moments before grid index j0 and η no longer needed by any window."""
        drop = j0 - self._cache_start
        if drop > 256:
            del self._m1[:drop], self._m3[:drop]
            self._cache_start = j0
        if self._offset is not None:
            keep_from = j0 - self.n_history - 1
            drop = min(keep_from - self._offset, len(self._eta) - 1)
            if drop > 1024:
                del self._eta[:drop]
                self._offset += drop


# ---- the coupling's hardware range ----------------------------------------------------------------------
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


# ---- one published sample -------------------------------------------------------------------------------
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


def pto_efforts(model, x, coupling_cc: float) -> tuple[float, float, float]:
    """(ring, spin_axis, flywheel) efforts [N m]: the generalised PTO torques on ψ, θ and ϑ.

    4-DOF: coupling torque M_c = c_c (ϑ̇ − N ψ̇); on the spin axis +M_c, on the ring N·M_c, on the flywheel
    −M_c; the generator M_g = c_g ω_shaft brakes its shaft (−M_g on the flywheel, option A; −M_g on the spin
    axis and −N·M_g on the ring, option B). 3-DOF (rigid): −M_g on spin axis and flywheel, −N·M_g on the ring.
    """
    N = model.device.gear_ratio
    mg = model.device.generator_cg * float(model.generator_speed(x))
    if model.dof == 3:
        return -N * mg, -mg, -mg
    mc = float(model.coupling_torque(x, coupling_cc))
    if model.generator_location == "flywheel":
        return N * mc, mc, -mc - mg
    return N * (mc - mg), mc - mg, -mc


# ---- the core -------------------------------------------------------------------------------------------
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
        self._excitation: _GridExcitation | None = None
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
        ring, spin, fly = pto_efforts(model, x, self.coupling.applied)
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


def parameter_defaults(device_file: str | None = None, path: str = PARAMETERS_FILE) -> dict[str, Any]:
    """The node's parameter defaults: ``ros__parameters`` of ``config/sim.yaml`` plus, from the device file
    (``device_file`` or the one sim.yaml names), ``coupling_cc_initial`` = its ``pto.coupling_cc``,
    ``initial_ring`` = ``calibration.initial_ring`` and ``initial_ring_speed`` = ``calibration.initial_ring_speed``
    × ω0 of the calibration's harmonic sea [rad/s] (the batch default)."""
    from gyropto_ros.model.parameters import load_device
    from gyropto_ros.waves import load_sea_state

    params = ros_parameters(path, "sim_node")
    if device_file is not None:
        params["device_file"] = device_file
    device = load_device(params.get("device_file", "gyropto.yaml"))
    cal = device.calibration
    params.setdefault("coupling_cc_initial", device.coupling_cc)
    params.setdefault("initial_ring", cal.initial_ring)
    params.setdefault("initial_ring_speed", cal.initial_ring_speed * load_sea_state(cal.harmonic_sea).peak_frequency)
    return params


# ---- building it ----------------------------------------------------------------------------------------
def build_core(config: SimConfig) -> SimCore:
    """The core with the device of ``config.device_file``, its hydrodynamics and an ElevationExcitation."""
    from gyropto_ros.model import ElevationExcitation, GyroptoModel, Stepper, load_device, load_hydrodynamics

    device = load_device(config.device_file)
    hydro = load_hydrodynamics(device)
    model = GyroptoModel(device, hydro, dof=config.dof)
    stepper = Stepper(model, config.control_period / config.substeps)
    converter = ElevationExcitation(hydro, config.wave_sample_period)
    x0 = model.initial_state(ring=config.initial_ring, ring_speed=config.initial_ring_speed)
    return SimCore(config, model, stepper, converter, x0)
