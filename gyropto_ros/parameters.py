"""Every node's parameters described once: meaning, unit, range, whether it may change at run time (pure).

The values live in ``config/<node>.yaml`` (the defaults of ``ros2 run`` too); this is the schema. From it come
the ParameterDescriptors each node declares (description, ``FloatingPointRange``/``IntegerRange``, read-only),
the range checks of the validation (``check``; the checks that relate two parameters stay with each node's
configuration), and the parameter tables of docs/interfaces.md (``markdown_table``, tested equal).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any, Mapping

from gyropto_ros.config import ConfigError, check_range, number


@dataclass(frozen=True)
class Param:
    name: str
    description: str
    unit: str = ""  # SI unit of the value; "" = dimensionless or not a number
    gt: float | None = None  # bounds of a number (exclusive gt/lt, inclusive ge/le)
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    integer: bool = False  # a whole number
    choices: tuple[str, ...] = ()  # the values a string may take
    items: int = 0  # a list of exactly this many entries (each within the bounds)
    dynamic: bool = False  # may change at run time (else read-only once the node runs)
    derived: str = ""  # where the default comes from when the node's YAML leaves the parameter out

    @property
    def lower(self) -> float | None:
        return self.gt if self.gt is not None else self.ge

    @property
    def upper(self) -> float | None:
        return self.lt if self.lt is not None else self.le

    def range_text(self) -> str:
        if self.choices:
            return " \\| ".join(self.choices)
        lo = "" if self.lower is None else f"{'>' if self.gt is not None else '≥'} {self.lower:g}"
        hi = "" if self.upper is None else f"{'<' if self.lt is not None else '≤'} {self.upper:g}"
        text = ", ".join(t for t in (lo, hi) if t)
        if self.integer:
            text = f"whole number{', ' + text if text else ''}"
        if self.items:
            text = f"{self.items} entries{', each ' + text if text else ''}"
        return text

    def check(self, value: Any, source: str) -> Any:
        """``value`` if within this schema (ConfigError naming the parameter, the value and the range)."""
        if self.choices:
            if value not in self.choices:
                raise ConfigError(f"{self.name} = {value!r} in {source}: must be one of {', '.join(self.choices)}")
            return value
        if self.items:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != self.items:
                raise ConfigError(f"{self.name} = {value!r} in {source}: must be a list of {self.items} entries")
            for v in value:
                self._check_number(v, source)
            return value
        if self.lower is not None or self.upper is not None or self.integer:
            return self._check_number(value, source)
        return value

    def _check_number(self, value, source):
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            return value  # not a number: its own node refuses it (a list of names, a string)
        v = number({self.name: value}, self.name, source, integer=self.integer)
        check_range(self.name, v, source, gt=self.gt, ge=self.ge, lt=self.lt, le=self.le)
        return value


def check(schema: tuple[Param, ...], values: Mapping[str, Any], source: str) -> None:
    """Each value of ``values`` that ``schema`` describes within its range (ConfigError otherwise)."""
    for p in schema:
        if p.name in values:
            p.check(values[p.name], source)


def by_name(schema: tuple[Param, ...]) -> dict[str, Param]:
    return {p.name: p for p in schema}


def markdown_table(schema: tuple[Param, ...], defaults: Mapping[str, Any]) -> str:
    """The docs table: parameter, ROS type, default (from the YAML), unit, range, run time, meaning."""
    rows = ["| parameter | type | default | unit | range | at run time | meaning |",
            "|---|---|---|---|---|---|---|"]
    for p in schema:
        value = defaults.get(p.name)
        default = _format(value) if p.name in defaults else p.derived
        kind = _ros_type(value) if p.name in defaults else "double"
        rows.append(f"| `{p.name}` | {kind} | {default} | {p.unit} | {p.range_text()} | "
                    f"{'yes' if p.dynamic else 'no'} | {_cell(p.description)} |")
    return "\n".join(rows)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _ros_type(value) -> str:
    """The ROS parameter type a YAML value gets: a 2.0 is a double, a 2 an integer (``-p x:=2`` is refused
    where a double is declared)."""
    if isinstance(value, (list, tuple)):
        return f"{_ros_type(value[0]) if value else 'string'}[{len(value)}]"
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "double"
    return "string"


def _format(value) -> str:
    if isinstance(value, str):
        return f'`"{value}"`' if value == "" else f"`{value}`"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, float) and math.isfinite(value):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "`[" + ", ".join(str(v) for v in value) + "]`"
    return str(value)


# ---- controller_node ------------------------------------------------------------------------------------------
CONTROLLER = (
    # node shell (fixed once the node runs)
    Param("autostart", "configure and activate at start-up, so that `ros2 run` alone works"),
    Param("joint_names", "the rig's names of float_pitch, float_yaw, ring, spin_axis, flywheel (in that order)",
          items=5),
    Param("command_output", "std_msgs/Float64, or Float64MultiArray for a ros2_control forward_command_controller",
          choices=("float64", "float64_multi_array")),
    Param("command_topic", '"" = coupling/cc_command; e.g. /coupling_controller/commands'),
    Param("safe_ack_timeout", "on deactivate, lifecycle shutdown and every exit: how long to wait for the safe "
          "c_c to be acknowledged", "s", gt=0),
    Param("cc_applied_joint", 'the joint_states entry whose effort is the applied c_c; "" = never reported'),
    Param("plan_device_file", "the device file (config/ or a path) of the predictive mode's model: float, "
          "hydrodynamics, gearing; its Jp and c_g are replaced by this controller's (or the identified ones); '' = "
          "no model, no predictive mode"),
    Param("stamp_source", "judge header.stamp, or stamp a measurement on arrival (a driver that does not stamp)",
          choices=("header", "arrival")),
    # coupling
    Param("coupling_cc_min", "lowest c_c the coupling takes (PLACEHOLDER)", "N m s", ge=0, dynamic=True),
    Param("coupling_cc_max", "highest c_c the coupling takes (PLACEHOLDER)", "N m s", gt=0, dynamic=True),
    Param("coupling_cc_safe", "the safe c_c: commanded whenever the estimate is not trusted and on every exit",
          "N m s", ge=0, dynamic=True),
    Param("coupling_cc_nominal", "the law's c_c at the reference speed", "N m s", ge=0, dynamic=True),
    Param("coupling_cc_rate_max", "slew limit of the command, per second of wall time (PLACEHOLDER)", "N m s/s",
          gt=0, dynamic=True),
    # law
    Param("law_reference_speed", "spin-axis speed at which the nominal applies (N ω of the design sea)", "rad/s",
          gt=0, dynamic=True),
    Param("law_speed_exponent", "the nominal scales as (synchronous speed / reference) ** exponent", dynamic=True),
    Param("law_speed_scale_max", "cap of that scale", gt=0, dynamic=True),
    Param("law_deficit_gain", "c_c change per unit relative speed deficit, in units of nominal", dynamic=True),
    Param("law_deviation_gain", "c_c change per unit |speed deficit|, in units of nominal", dynamic=True),
    Param("law_slip_gain", "c_c change per unit slip-ratio excess, in units of nominal", dynamic=True),
    Param("law_fast_time", "low-pass of |θ̇| (removes the 2ω ripple)", "s", gt=0, dynamic=True),
    Param("law_slow_time", "low-pass giving the synchronous reference speed", "s", gt=0, dynamic=True),
    Param("law_deadband", "hysteresis half-width of the target", "N m s", ge=0, dynamic=True),
    Param("law_min_speed", "below this flywheel speed the law holds the safe c_c", "rad/s", gt=0, dynamic=True),
    Param("law_slip_std_max", "the estimate is trusted only with a slip σ below this", "rad/s", gt=0,
          dynamic=True),
    Param("law_margin_reference", "lock margin Jp·Φ/c_g (Φ: RMS float tilt; Jp, c_g: this controller's) at which "
          "the margin factor is 1", "s", gt=0, dynamic=True),
    Param("law_margin_exponent", "the nominal also scales as (lock margin / reference) ** exponent; 0: off, and the "
          "float-tilt statistics are not kept", dynamic=True),
    Param("law_tilt_time", "time constant of the float-tilt statistics", "s", gt=0, dynamic=True),
    Param("law_identify_window", "window of the online identification of Jp and c_g from the encoders (the "
          "flywheel's equation integrated over it); the lock margin then uses the identified Jp/c_g; 0: off (the "
          "configured inertia_flywheel_polar and generator_cg)", "s", ge=0, le=60, dynamic=True),
    Param("law_identify_memory", "forgetting time constant of the identifications' least squares (Jp and c_g; "
          "the float's inertia)", "s", gt=0,
          dynamic=True),
    Param("law_identify_min_time", "windows' length behind the identification before its Jp/c_g is used (and "
          "only within 1/2–2 × the configured ratio); the same for the float's inertia", "s", ge=0, dynamic=True),
    Param("law_identify_rate_span", "samples each side of the identifications' rates (Jp and c_g; the float's "
          "inertia; law_identify_rate_method says how they are taken): encoder noise on a rate biases what it "
          "identifies toward 0, a longer span takes noise out and, for central differences, adds the difference's "
          "own error (a factor 1 − (span ω Δt)²/6 on a motion of ω rad/s); longer central differences read the "
          "driver's gain better but cost the control (docs/control.md §2)",
          integer=True, ge=1, le=20, dynamic=True),
    Param("law_identify_rate_method", "how the identifications' rates come from the 2·span + 1 samples about "
          "them: central (the difference of the ends) or quartic (the slope of a least-squares quartic through "
          "them at their own stamps, a Savitzky-Golay differentiator where they are equally spaced: its error is "
          "of order (span ω Δt)⁴, so a long span takes the noise out without reading the rates slow)",
          choices=("central", "quartic"), dynamic=True),
    Param("law_identify_float_window", "window of the online identification of the float's inertia J1 from the "
          "encoders and the wave preview (the float's equations integrated over it, the model's hydrodynamics); "
          "the predictive mode's model then uses it (within 1/2–2 × the device file's); 0: off (the device "
          "file's float)", "s", ge=0, le=60, dynamic=True),
    Param("law_identify_float_fit", "what the float's identification fits: inertia (J1 alone, with the law's "
          "Jp in the gyroscopic moment), joint (J1 and that Jp together; the model takes J1), joint_driver (also "
          "the ratio of that Jp to the law's, the coupling driver's gain, in the model), joint_driver_warned "
          "(inertia, and joint_driver while the driver-gain warning of law_driver_gain_tolerance holds), reader "
          "(the J1 of the driver-gain reader's joint fit, quartic slopes, the driver's gain not in the model), "
          "reader_driver (that J1 and the reader's driver gain, one fit's, in the model), reader_driver_warned "
          "(inertia, and reader_driver while the warning holds), reader_driver_strong (inertia, and reader_driver "
          "while the warning holds with the gain read above 1); the reader's fits need law_driver_gain_span > 0",
          choices=("inertia", "joint", "joint_driver", "joint_driver_warned", "reader", "reader_driver",
                   "reader_driver_warned", "reader_driver_strong"), dynamic=True),
    Param("law_driver_gain_tolerance", "the diagnostics warn (WARN while tracking, the estimate named) when the "
          "float's identification reads the coupling driver's gain (the ratio of the float's Jp to the "
          "flywheel's, law_plan_driver_gain_estimate) further from 1 than this, until it is back within 0.8 x "
          "this: a driver that applies another c_c than it is commanded; 0: never", ge=0, le=1, dynamic=True),
    Param("law_driver_gain_span", "the coupling driver's gain (law_plan_driver_gain_estimate, its warning, and the "
          "model's with joint_driver or reader_driver; with the float's fits reader and reader_driver, the "
          "model's J1 too) read by a second pair of identifications, the flywheel's and the float's joint fit, "
          "with quartic slopes over this many samples each side, which encoder noise does not push "
          "up; the control's identifications are untouched; 0: the control's pair reads it. Needs "
          "law_identify_window and law_identify_float_window > 0", integer=True, ge=0, le=20, dynamic=True),
    Param("law_plan_every", "predictive mode: a new choice of c_c this often, from the device model run "
          "law_plan_horizon ahead on the wave preview (wave/elevation); 0: off (the law alone)", "s", ge=0, le=60,
          dynamic=True),
    Param("law_plan_horizon", "how far ahead the predictive mode runs the model; the wave preview must reach "
          "this + 2.1 s beyond the clock (the excitation filter's 2 s and a margin)", "s", gt=0, le=60, dynamic=True),
    Param("law_plan_slack", "the predictive mode takes the most energy among the candidates whose share of the "
          "horizon in the sync band is within this of the best candidate's", ge=0, le=1, dynamic=True),
    Param("law_plan_ensemble_spread", "the predictive mode scores each candidate by its mean over three models "
          "of the float, J1 × (1 − this, 1, 1 + this) (for a J1 known only to a few per cent; three times the "
          "evaluation's work); 0: the one model", ge=0, le=0.2, dynamic=True),
    Param("law_plan_peak_frequency", "ω0 of the sync band the predictive mode holds (the programmed sea's peak); "
          "0: the peak of the wave preview's periodogram", "rad/s", ge=0, dynamic=True),
    Param("law_plan_delay", "a predictive choice made from the measurement at t takes effect at the first one at "
          "or after t + this (the prediction holds the target in effect until then): the time its evaluation is "
          "given beside the measurements; in a node on the wall clock a choice not ready by then takes effect "
          "when it is, counted late in the diagnostics", "s", ge=0, le=2, dynamic=True),
    Param("law_utilisation_gain", "rate of the lock-utilisation factor: d ln(factor)/dt = gain · (reference − "
          "utilisation peak); 0: off (with law_utilisation_proportional 0 the lock phase is not kept)", "1/s", ge=0,
          dynamic=True),
    Param("law_utilisation_proportional", "the lock-utilisation factor is also multiplied by exp(this · (reference "
          "− utilisation)): stiffer while the lock has margin, softer as it nears its fold; 0: off", ge=0,
          dynamic=True),
    Param("law_utilisation_reference", "share of the ring's drive capacity the factor steers the utilisation "
          "peak to (the lock breaks at 1)", gt=0, le=1, dynamic=True),
    Param("law_utilisation_time", "averaging time of the float motion demodulated by the ring (its co-rotating "
          "part)", "s", gt=0, dynamic=True),
    Param("law_utilisation_release", "release time of the utilisation peak tracker (its attack is instant)", "s",
          gt=0, dynamic=True),
    Param("law_utilisation_factor_min", "lower bound of the lock-utilisation factor", gt=0, le=1, dynamic=True),
    Param("law_utilisation_factor_max", "upper bound of the lock-utilisation factor", ge=1, dynamic=True),
    # time
    Param("watchdog_timeout", "stale (safe c_c) after this long without an accepted measurement", "s", gt=0,
          dynamic=True),
    Param("time_jump_forward", "a forward stamp gap beyond this restarts the estimate", "s", gt=0, dynamic=True),
    Param("clock_step_tolerance", "stamps advancing this much more than their arrival times: a clock step",
          "s", gt=0, dynamic=True),
    # encoder consistency
    Param("max_acceleration", "an encoder sample implying more, after its last good ones, is implausible "
          "(PLACEHOLDER)", "rad/s²", gt=0, dynamic=True),
    Param("outlier_counts", "... and only if it departs by more than this many counts", "counts", gt=0,
          dynamic=True),
    Param("fault_outliers", "implausible samples of one encoder within fault_window that make a fault", ge=1,
          integer=True, dynamic=True),
    Param("fault_window", "samples over which implausible ones are counted", "samples", ge=1, integer=True,
          dynamic=True),
    Param("fault_recovery_samples", "consecutive consistent samples that end a fault", "samples", ge=1,
          integer=True, dynamic=True),
    Param("recovery_sigma", "consistent also means a flywheel innovation below this", "σ", gt=0, dynamic=True),
    Param("fault_recovery_counts", "... and each faulty encoder turned by more than this many counts over those "
          "samples (a frozen count never ends a fault)", "counts", gt=0, dynamic=True),
    Param("adaptation_window", "time constant of the spin-axis process-noise adaptation", "samples", ge=1,
          integer=True, dynamic=True),
    # estimator
    Param("counts_per_rev", "encoder resolution of the spin axis and flywheel (PLACEHOLDER)", "counts/rev", gt=0,
          dynamic=True),
    Param("encoder_noise", "encoder noise on top of quantisation (PLACEHOLDER)", "rad", ge=0, dynamic=True),
    Param("inertia_flywheel_polar", "Jp as the controller knows it (PLACEHOLDER)", "kg m²", gt=0, dynamic=True),
    Param("generator_cg", "c_g as the controller knows it (PLACEHOLDER)", "N m s", ge=0, dynamic=True),
    Param("spin_axis_jerk_density", "white-jerk density of θ, the floor of its adaptation", "rad²/s⁵", gt=0,
          dynamic=True),
    Param("flywheel_accel_density", "white-acceleration density of ϑ̇ beyond the model", "rad²/s³", gt=0,
          dynamic=True),
    Param("initial_speed_std", "prior σ of the speeds at a (re)start", "rad/s", gt=0, dynamic=True),
    Param("initial_accel_std", "prior σ of the spin-axis acceleration at a (re)start", "rad/s²", gt=0,
          dynamic=True),
)

# ---- sim_node -------------------------------------------------------------------------------------------------
SIM = (
    Param("mode", "lockstep (waits for each command) or real_time (paced by the wall clock)",
          choices=("lockstep", "real_time")),
    Param("control_rate", "control periods per second of sim time", "Hz", gt=0, le=10000),
    Param("physics_step", "RK4 step, at most the control period and shortened to divide it", "s", gt=0),
    Param("dof", "3 (rigid spin axis) or 4 (magnetic coupling, flywheel its own DOF)", ge=3, le=4, integer=True),
    Param("duration", "sim time to run; 0 = until stopped", "s", ge=0),
    Param("device_file", "the device file (config/ or a path)"),
    Param("coupling_cc_min", "hardware range of the coupling: commands below are clamped (PLACEHOLDER)", "N m s",
          ge=0),
    Param("coupling_cc_max", "commands above are clamped; > coupling_cc_min (PLACEHOLDER)", "N m s", gt=0),
    Param("coupling_cc_initial", "applied until the first command; within the coupling's range", "N m s", ge=0,
          derived="device file: `pto.coupling_cc`"),
    Param("initial_ring", "ψ(0)", "rad", derived="device file: `calibration.initial_ring`"),
    Param("initial_ring_speed", "ψ̇(0), the flywheel at N ψ̇(0)", "rad/s",
          derived="device file: `calibration.initial_ring_speed` × ω0"),
    Param("command_timeout", "lockstep wait for each reply, wall time; 0 = never wait", "s", ge=0),
    Param("command_timeouts_before_free_run", "consecutive timeouts, then run on without waiting", ge=1,
          integer=True),
    Param("wave_timeout", "lockstep wait for the wave stream to cover the next period, wall time", "s", gt=0),
    Param("wave_sample_rate", "the grid of wave/elevation stamps (the wave node's rate)", "Hz", gt=0, le=10000),
    Param("max_abs_elevation", "|η| above this is absurd: rejected and counted", "m", gt=0),
    Param("max_wave_lead", "samples further ahead of the sim clock are rejected", "s", gt=0),
    Param("diagnostics_period", "/diagnostics period, wall time", "s", gt=0),
    Param("real_time_priority", "real_time mode: SCHED_FIFO priority of the process; 0 = unchanged", ge=0, le=99,
          integer=True),
    Param("encoder_counts", "counts per revolution of each joint's encoder, contract order; 0 = ideal "
          "(PLACEHOLDER)", "counts/rev", ge=0, integer=True, items=5),
    Param("position_noise", "σ of each encoder's noise before quantisation (PLACEHOLDER)", "rad", ge=0, items=5),
    Param("velocity_noise", "σ of each velocity's noise (PLACEHOLDER)", "rad/s", ge=0, items=5),
    Param("sensor_seed", "seed of the sensor noise (same seed, same measured stream)", ge=0, integer=True),
)

# ---- wave_node ------------------------------------------------------------------------------------------------
WAVE = (
    Param("clock", "sim: follow the simulator's /clock (lockstep and real time alike); wall: the wall clock "
          "(no simulator)", choices=("sim", "wall")),
    Param("preset", "a sea state of config/sea_states.yaml"),
    Param("seed", "overrides a spectral preset's seed; -1 = the preset's own", ge=-1, integer=True),
    Param("sample_rate", "samples per second; stamps k / sample_rate in whole nanoseconds", "Hz", gt=0,
          le=10000),
    Param("preview_horizon", "every sample stamped up to clock + this is published; (preview_horizon + history) "
          "× sample_rate ≤ 4000, the stream's queue depth", "s", ge=0),
    Param("history", "seconds of past published at a (re)start", "s", ge=0),
    Param("start_time", "sea time of the first sample", "s", ge=0),
    Param("record_csv", 'a measured (t [s], η [m]) CSV instead of the preset; "" = none'),
    Param("record_method", "interpolation of the record", choices=("cubic", "linear")),
    Param("frame_id", "header.frame_id of the samples"),
    Param("wait_for_subscribers", "the stream starts once this many wave/elevation subscriptions matched", ge=0,
          integer=True),
    Param("wait_for_node", 'and one of them belongs to the node of this name ("" = any)'),
    Param("wall_clock_period", "publishing tick on the wall clock", "s", gt=0),
    Param("diagnostics_period", "/diagnostics period, wall time", "s", gt=0),
)

# ---- bag_record, bag_play ------------------------------------------------------------------------------------
RECORD = (
    Param("output", 'bag folder; "" = gyropto_<UTC time>; an existing one is refused'),
    Param("topics", "fnmatch patterns of the topics to record (`*` crosses `/`); relative ones resolve in the "
          "node's namespace: `*` is every topic of it"),
    Param("discovery_period", "how often the graph is searched for new matching topics", "s", gt=0),
    Param("diagnostics_period", "/diagnostics period (the counts per topic), wall time", "s", gt=0),
)

PLAY = (
    Param("bag", "the bag folder (required)"),
    Param("rate", "time scale of the recorded timing (2.0 = twice as fast)", gt=0),
    Param("as_fast_as_possible", "no timing: published back to back"),
    Param("start_offset", "skip this much of the bag's start", "s", ge=0),
    Param("topics", "fnmatch patterns of the topics to play; relative ones resolve in the node's namespace, "
          "`/*` is every topic"),
    Param("remap", '`["from:=to", ...]`; relative names resolve in the node\'s namespace; quote each rule on '
          "the command line"),
    Param("clock", "publish /clock from the bag's stamps before each message (the recorded /clock is then not "
          "replayed)"),
    Param("wait_for_subscribers", "wait up to this long until every played topic has a subscriber", "s", ge=0),
    Param("delay", "then this much more, so discovery settles on the subscribers' side too", "s", ge=0),
    Param("handshake_topic", "lockstep replay: after each message on this topic (its name in the bag) wait for "
          'one on handshake_reply; "" = none'),
    Param("handshake_reply", "the reply topic (e.g. coupling/cc_command)"),
    Param("handshake_timeout", "wait for a reply up to this long (timeouts are counted)", "s", ge=0),
    Param("handshake_output", 'a bag folder to write every reply into; "" = none'),
)

NODES = {"controller_node": CONTROLLER, "sim_node": SIM, "wave_node": WAVE, "bag_record": RECORD, "bag_play": PLAY}
# each executable's parameter file in config/: its defaults (``ros2 run`` without a params file), what the
# launch file, the closed loop and the docs tables take
PARAMETER_FILES = {"controller_node": "controller.yaml", "sim_node": "sim.yaml", "wave_node": "wave.yaml",
                   "bag_record": "bag_record.yaml", "bag_play": "bag_play.yaml"}


# ---- the tables of docs/interfaces.md -------------------------------------------------------------------------
_BEGIN = "<!-- parameters of {node}: generated by `python -m gyropto_ros.parameters --write docs/interfaces.md` -->"
_END = "<!-- end of the parameters of {node} -->"


def node_table(node: str) -> str:
    """The parameter table of ``node``, defaults from its ``config/`` file."""
    from gyropto_ros.config import ros_parameters

    return markdown_table(NODES[node], ros_parameters(PARAMETER_FILES[node], node))


def render_docs(text: str) -> str:
    """``text`` with each node's table (between its two markers) made anew from the schema and the YAML."""
    for node in NODES:
        begin, end = _BEGIN.format(node=node), _END.format(node=node)
        head, sep, rest = text.partition(begin)
        if not sep:
            raise ConfigError(f"no table of {node} in the docs: the line {begin!r} is missing")
        _, sep, tail = rest.partition(end)
        if not sep:
            raise ConfigError(f"the table of {node} in the docs does not end: the line {end!r} is missing")
        text = f"{head}{begin}\n{node_table(node)}\n{end}{tail}"
    return text


def main(argv: list[str] | None = None) -> int:
    import argparse
    from pathlib import Path

    ap = argparse.ArgumentParser(prog="python -m gyropto_ros.parameters",
                                 description="Write (or check) the parameter tables of a docs file.")
    ap.add_argument("docs", type=Path)
    ap.add_argument("--write", action="store_true", help="rewrite the file (default: only check it)")
    args = ap.parse_args(argv)
    text = args.docs.read_text(encoding="utf-8")
    new = render_docs(text)
    if args.write:
        if new != text:
            args.docs.write_text(new, encoding="utf-8")
        return 0
    if new != text:
        print(f"{args.docs}: the parameter tables differ from gyropto_ros/parameters.py and config/; "
              f"rewrite them with --write", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
