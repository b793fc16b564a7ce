"""The simulator's parameters: ``SimConfig`` (validated, SI units) and the node's defaults
(``config/sim.yaml`` plus the device file). Meaning of each: docs/interfaces.md ("sim_node")."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any, Mapping

from gyropto_ros.config import ConfigError, check_range, number, ros_parameters
from gyropto_ros.contract import JOINT_NAMES
from gyropto_ros.model.sensors import SensorConfig
from gyropto_ros.parameters import SIM, by_name, check

MODES = by_name(SIM)["mode"].choices
PARAMETERS = "sim_node parameters"
PARAMETERS_FILE = "sim.yaml"  # in config/: the node's parameters, also its defaults
NODE_KEY = "/**/sim_node"
JOINTS = len(JOINT_NAMES)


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
    # the sensor model of joint_states, per joint in contract order (model.sensors)
    encoder_counts: tuple[int, ...] = (0,) * JOINTS  # counts per revolution, 0 = ideal
    position_noise: tuple[float, ...] = (0.0,) * JOINTS  # rad
    velocity_noise: tuple[float, ...] = (0.0,) * JOINTS  # rad/s
    sensor_seed: int = 0
    source: str = PARAMETERS

    def __post_init__(self):
        """Each value within its schema range (``parameters.SIM``), then the relations between them: the
        one place a bound is checked, whether the values come from the node's parameters or not."""
        src = self.source
        values = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "source"}
        for key in ("control_rate", "physics_step", "duration", "coupling_cc_min", "coupling_cc_max",
                    "coupling_cc_initial", "command_timeout", "wave_timeout", "wave_sample_rate",
                    "max_abs_elevation", "max_wave_lead", "diagnostics_period", "initial_ring",
                    "initial_ring_speed"):
            number(values, key, src)  # a finite number
        check(SIM, values, src)
        for key in ("encoder_counts", "position_noise", "velocity_noise"):
            object.__setattr__(self, key, tuple(values[key]))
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

    @cached_property
    def sensor(self) -> SensorConfig:
        """The sensor model's configuration (encoder counts, noise, seed)."""
        return SensorConfig(self.encoder_counts, self.position_noise, self.velocity_noise, self.sensor_seed,
                            self.source)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], source: str = PARAMETERS) -> "SimConfig":
        """From the node's parameter values (names as in docs/interfaces.md); ``__post_init__`` checks them
        (ConfigError names the parameter, the value and the range)."""
        names = [f.name for f in fields(cls) if f.name != "source"]
        return cls(**{k: values[k] for k in names if k in values}, source=source)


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


def load_sim_config(device_file: str | None = None, path: str = PARAMETERS_FILE) -> SimConfig:
    """``SimConfig`` of ``config/sim.yaml`` and its device file (``parameter_defaults``): what the batch twin
    measures with (sensor model, control rate) when it stands in for the node."""
    return SimConfig.from_parameters(parameter_defaults(device_file, path), source=f"config/{path}")
