"""The topic contract, written once (pure: no rclpy, so the model and the controller core share it).

Topic names are relative: they resolve in the node's namespace, ``gyropto`` by default (set by the launch or by
``-r __ns:=/rig1``); ``/diagnostics`` is absolute, ``/clock`` too (a launch of several devices remaps it into
each namespace). All quantities SI (REP 103): rad, rad/s, N m, N m s, W, m, s. ``TOPICS`` gives each topic's
type and the QoS its publishers offer and its subscribers request; ``io/contract.py`` turns them into rclpy
profiles for every node and the recorder. Documented in docs/interfaces.md.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_NAMESPACE = "gyropto"

# ---- joints of joint_states and sim/truth, in this order (φ1, φ3, ψ, θ = Nψ, ϑ) -----------------------------
FLOAT_PITCH = "float_pitch"
FLOAT_YAW = "float_yaw"
RING = "ring"
SPIN_AXIS = "spin_axis"
FLYWHEEL = "flywheel"
JOINT_NAMES = (FLOAT_PITCH, FLOAT_YAW, RING, SPIN_AXIS, FLYWHEEL)
SPIN_AXIS_INDEX, FLYWHEEL_INDEX = JOINT_NAMES.index(SPIN_AXIS), JOINT_NAMES.index(FLYWHEEL)
# a pseudo-joint of joint_states, sim/truth and controller/estimate: its effort is a coupling coefficient c_c
# [N m s] (applied over the period ending at the stamp; in the estimate, the command that answered it);
# position and velocity NaN. A rig that does not report the applied c_c leaves it out (io/convert.py).
COUPLING = "coupling"
# controller/estimate: velocity = estimate [rad/s], effort = its variance [rad²/s²]; the coupling entry's
# effort is the command [N m s]
ESTIMATE_NAMES = (SPIN_AXIS, FLYWHEEL, "slip", COUPLING)


# ---- QoS, as data ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Qos:
    """A QoS profile: KEEP_LAST ``depth``; ``reliable`` or best effort; ``latched`` = TRANSIENT_LOCAL."""

    depth: int
    reliable: bool = True
    latched: bool = False


# Measurements are offered RELIABLE (a recorder loses none) and taken BEST_EFFORT: a best-effort subscriber
# matches both a reliable simulator and a best-effort rig driver; 1000 deep: 1 s at 1 kHz through a stall.
MEASUREMENT_PUBLISH = Qos(1000)
MEASUREMENT_SUBSCRIBE = Qos(1000, reliable=False)
# Commands: applied in order, the newest wins; deep, so that a recorder that falls behind loses none.
COMMAND = Qos(1000)
# The wave stream runs ahead of the clock by its preview horizon: deep enough to hold it.
WAVE_STREAM = Qos(4000)
# For late joiners (recorders, dashboards).
LATCHED = Qos(1, latched=True)
CLOCK_QOS = Qos(10)
DIAGNOSTICS_QOS = Qos(10)


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  # "package/msg/Type", as rosbag2 stores it
    publish: Qos
    subscribe: Qos
    meaning: str


WAVE_ELEVATION = "wave/elevation"
WAVE_DESCRIPTION = "wave/description"
JOINT_STATES = "joint_states"
GENERATOR_POWER = "generator/power"
CC_COMMAND = "coupling/cc_command"
CONTROLLER_ESTIMATE = "controller/estimate"
SIM_TRUTH = "sim/truth"
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"

TOPICS = {t.name: t for t in (
    Topic(WAVE_ELEVATION, "geometry_msgs/msg/PointStamped", WAVE_STREAM, WAVE_STREAM,
          "point.z = free-surface elevation η [m] at the float reference point; stamp = the time it applies"),
    Topic(WAVE_DESCRIPTION, "std_msgs/msg/String", LATCHED, LATCHED, "the sea state (JSON)"),
    Topic(JOINT_STATES, "sensor_msgs/msg/JointState", MEASUREMENT_PUBLISH, MEASUREMENT_SUBSCRIBE,
          "measured joints [rad, rad/s, N m] and the coupling entry (applied c_c [N m s])"),
    Topic(GENERATOR_POWER, "std_msgs/msg/Float64", MEASUREMENT_PUBLISH, MEASUREMENT_SUBSCRIBE,
          "generator power [W]"),
    Topic(CC_COMMAND, "std_msgs/msg/Float64", COMMAND, COMMAND, "commanded c_c [N m s]"),
    Topic(CONTROLLER_ESTIMATE, "sensor_msgs/msg/JointState", MEASUREMENT_PUBLISH, MEASUREMENT_SUBSCRIBE,
          "estimated speeds and slip [rad/s] with variances, and the command that answered [N m s]"),
    Topic(SIM_TRUTH, "sensor_msgs/msg/JointState", MEASUREMENT_PUBLISH, MEASUREMENT_SUBSCRIBE,
          "noise-free joints, as joint_states"),
    Topic(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", DIAGNOSTICS_QOS, DIAGNOSTICS_QOS,
          "every node's status; the status name is the node's fully qualified name"),
    Topic(CLOCK, "rosgraph_msgs/msg/Clock", CLOCK_QOS, CLOCK_QOS, "simulation time"),
)}


def resolve(topic: str, namespace: str = DEFAULT_NAMESPACE) -> str:
    """The fully qualified name of a contract topic in ``namespace`` (absolute names stay)."""
    if topic.startswith("/"):
        return topic
    ns = "/" + namespace.strip("/")
    return f"{ns}/{topic}" if ns != "/" else f"/{topic}"
