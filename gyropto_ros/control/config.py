"""``ControllerConfig``: the controller's parameters, loaded from ``config/controller.yaml``.

The file is a ROS parameter file (``/**/controller_node: ros__parameters: {...}``) so that the node and the
pure core read the same values: one source of truth; their meaning, unit and range are in
``gyropto_ros/parameters.py`` (``CONTROLLER``). Keys are flat (ROS parameter names). The node shell's keys
(joint names, command output, ...: the schema's read-only ones) are ``NODE_KEYS``; everything else belongs to
``ControllerConfig`` and is validated here, with errors that name the file, the key, the value and the range.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Any, Mapping

from gyropto_ros.config import ConfigError, check_range, choice, number, ros_parameters
from gyropto_ros.parameters import CONTROLLER, by_name, check

CONFIG_FILE = "controller.yaml"
NODE_KEYS = tuple(p.name for p in CONTROLLER if not p.dynamic)  # the node shell's, fixed once it runs
COMMAND_OUTPUTS = by_name(CONTROLLER)["command_output"].choices
STAMP_SOURCES = by_name(CONTROLLER)["stamp_source"].choices


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the pure controller needs; values come from ``config/controller.yaml`` only (no defaults
    here: one source of truth). See docs/control.md for the meaning of each gain."""

    # hardware range and defaults of the coupling [N m s]
    coupling_cc_min: float
    coupling_cc_max: float
    coupling_cc_safe: float
    coupling_cc_nominal: float
    coupling_cc_rate_max: float  # [N m s / s]
    # semi-active law (docs/control.md)
    law_reference_speed: float  # [rad/s] spin-axis speed at which the nominal applies (N·ω of the design sea)
    law_speed_exponent: float  # nominal scales as (reference speed / law_reference_speed) ** exponent
    law_speed_scale_max: float  # cap of that scale factor (no run-away when the ring locks above ω0)
    law_deficit_gain: float  # c_c change per unit relative ring-speed deficit, in units of nominal
    law_deviation_gain: float  # c_c change per unit |relative speed deficit|, in units of nominal
    law_slip_gain: float  # c_c change per unit slip ratio excess, in units of nominal
    law_fast_time: float  # [s] low-pass of the spin-axis speed (removes the 2ω ripple)
    law_slow_time: float  # [s] low-pass giving the synchronous reference speed
    law_deadband: float  # [N m s] hysteresis: the target moves only by more than this
    law_min_speed: float  # [rad/s] below this flywheel speed the law holds the safe c_c
    law_slip_std_max: float  # [rad/s] the law acts only on estimates better than this
    law_margin_reference: float  # [s] lock margin Jp·Φ/ĉ_g at which the margin factor is 1
    law_margin_exponent: float  # nominal also scales as (margin / law_margin_reference) ** exponent
    law_tilt_time: float  # [s] time constant of the float-tilt statistics
    law_identify_window: float  # [s] window of the online (Jp, c_g) identification; 0: off (the margin uses Jp, c_g)
    law_identify_memory: float  # [s] forgetting time constant of the identifications
    law_identify_min_time: float  # [s] of windows before the identified Jp/c_g (and J1) is used
    law_identify_rate_span: int  # samples each side of the identifications' rates
    law_identify_rate_method: str  # "central" | "quartic": the rates' difference or Savitzky-Golay slope
    law_identify_float_window: float  # [s] window of the float inertia's identification (predictive mode); 0: off
    law_identify_float_fit: str  # "inertia" | "joint" | "joint_driver" | "joint_driver_warned" | "reader"
    #                              | "reader_driver" | "reader_driver_warned" | "reader_driver_strong"
    law_driver_gain_tolerance: float  # the diagnostics warn when the driver's gain estimate is off 1 by more; 0: never
    law_driver_gain_span: int  # the driver-gain reader's quartic slopes, samples each side; 0: the control's pair
    law_plan_every: float  # [s] predictive mode: a choice this often; 0: off
    law_plan_horizon: float  # [s] how far ahead the model runs
    law_plan_slack: float  # in-band share a candidate may lose against the best one
    law_plan_ensemble_spread: float  # J1 × (1 ∓ this) beside J1 in the choice's score (a mean); 0: J1 alone
    law_plan_peak_frequency: float  # [rad/s] ω0 of the band; 0: from the wave preview
    law_plan_delay: float  # [s] from the measurement a choice is made from to the one it takes effect at
    law_utilisation_gain: float  # [1/s] d ln(factor)/dt = gain · (reference − utilisation peak); 0: off
    law_utilisation_proportional: float  # the factor also × exp(this · (reference − utilisation)); 0: off
    law_utilisation_reference: float  # share of the ring's drive capacity the factor aims at (lock breaks at 1)
    law_utilisation_time: float  # [s] averaging of the ring-demodulated float motion
    law_utilisation_release: float  # [s] release time of the utilisation peak tracker
    law_utilisation_factor_min: float  # bounds of the factor
    law_utilisation_factor_max: float
    # watchdog and time handling [s]
    watchdog_timeout: float
    time_jump_forward: float
    clock_step_tolerance: float  # stamps that advance this much more than their arrival times: a clock step
    # encoder consistency: plausibility, faults, adaptation (docs/control.md, "Faults")
    max_acceleration: float  # [rad/s²] an encoder sample implying more (from the last good ones) is an outlier
    outlier_counts: float  # [counts] ... and only if it departs by more than this many counts
    fault_outliers: float  # outliers of one encoder within fault_window samples that make a fault
    fault_window: float  # [samples]
    fault_recovery_samples: float  # consecutive consistent samples that end a fault
    recovery_sigma: float  # [σ] "consistent" also means a flywheel innovation below this
    fault_recovery_counts: float  # [counts] ... and each faulty encoder turned by more than this over the run
    adaptation_window: float  # [samples] time constant of the spin-axis noise adaptation
    # estimator: encoders
    counts_per_rev: float
    encoder_noise: float  # [rad] standard deviation on top of quantisation
    # estimator: rig model (placeholders of the rig, not the simulator's code)
    inertia_flywheel_polar: float  # Jp [kg m²]
    generator_cg: float  # c_g [N m s]
    spin_axis_jerk_density: float  # white-jerk spectral density of θ [rad²/s⁵]
    flywheel_accel_density: float  # white-acceleration density of ϑ̇ beyond the model [rad²/s³]
    initial_speed_std: float  # [rad/s] prior of the speeds at (re)initialisation
    initial_accel_std: float  # [rad/s²] prior of the spin-axis acceleration

    def __post_init__(self):
        self.validate()

    def validate(self, source: str | None = None) -> None:
        """Each value within its schema range (``parameters.CONTROLLER``), then the relations between them."""
        src = source or f"config/{CONFIG_FILE}"
        for f in fields(self):
            if f.type != "str":
                number({f.name: getattr(self, f.name)}, f.name, src)  # a finite number
        check(CONTROLLER, dataclasses.asdict(self), src)
        if not self.coupling_cc_max > self.coupling_cc_min:
            raise ConfigError(f"coupling_cc_max = {self.coupling_cc_max} in {src}: must be > coupling_cc_min "
                              f"({self.coupling_cc_min})")
        for key in ("coupling_cc_safe", "coupling_cc_nominal"):
            check_range(key, getattr(self, key), src, ge=self.coupling_cc_min, le=self.coupling_cc_max)
        if not self.law_slow_time > self.law_fast_time:
            raise ConfigError(f"law_slow_time = {self.law_slow_time} in {src}: must be > law_fast_time "
                              f"({self.law_fast_time})")
        if not self.fault_outliers <= self.fault_window:
            raise ConfigError(f"fault_outliers = {self.fault_outliers} in {src}: must be <= fault_window "
                              f"({self.fault_window})")
        if not self.clock_step_tolerance < self.time_jump_forward:
            raise ConfigError(f"clock_step_tolerance = {self.clock_step_tolerance} in {src}: must be < "
                              f"time_jump_forward ({self.time_jump_forward})")
        if not self.time_jump_forward > self.watchdog_timeout:
            raise ConfigError(f"time_jump_forward = {self.time_jump_forward} in {src}: must be > "
                              f"watchdog_timeout ({self.watchdog_timeout})")
        check_range("law_deadband", self.law_deadband, src, lt=self.coupling_cc_max - self.coupling_cc_min)
        if self.law_identify_float_fit.startswith("reader") and self.law_driver_gain_span == 0:
            raise ConfigError(f"law_identify_float_fit = {self.law_identify_float_fit} in {src}: needs the "
                              f"driver-gain reader (law_driver_gain_span > 0, not 0)")

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], source: str | None = None) -> "ControllerConfig":
        """Build from flat parameters; node-shell keys are ignored, unknown keys are errors."""
        src = source or f"config/{CONFIG_FILE}"
        known = set(cls.keys())
        unknown = sorted(k for k in values if k not in known and k not in NODE_KEYS)
        if unknown:
            raise ConfigError(f"unknown parameter(s) {', '.join(unknown)} in {src}: known are "
                              f"{', '.join(sorted(known | set(NODE_KEYS)))}")
        obj = cls.__new__(cls)  # bypass __post_init__ so that errors name this source
        schema = by_name(CONTROLLER)
        for f in fields(cls):
            value = (choice(values, f.name, schema[f.name].choices, src) if f.type == "str"
                     else number(values, f.name, src))
            object.__setattr__(obj, f.name, value)
        obj.validate(src)
        return obj

    def replace(self, source: str | None = None, **changes) -> "ControllerConfig":
        """A validated copy with ``changes`` (e.g. gains set at run time)."""
        merged = {**dataclasses.asdict(self), **changes}
        return ControllerConfig.from_mapping(merged, source)


def node_parameters(path: str = CONFIG_FILE) -> dict[str, Any]:
    """The ``ros__parameters`` mapping of ``controller_node`` in ``path`` (all keys, core and node)."""
    return ros_parameters(path, "controller_node")


def load_controller_config(path: str = CONFIG_FILE) -> ControllerConfig:
    """``ControllerConfig`` from the controller's ROS parameter file (default ``config/controller.yaml``)."""
    return ControllerConfig.from_mapping(node_parameters(path), f"config/{path}" if path == CONFIG_FILE else path)
