"""The topic contract of ../shared/DESIGN.md, written once. Documented in docs/interfaces.md.

Nodes live in the namespace ``/gyropto``; the relative names below resolve there. ``/diagnostics`` and
``/clock`` are absolute. All quantities are SI (REP 103): rad, rad/s, N m, N m s, W, m, s.

This module imports rclpy's QoS types only; it holds no simulator or controller logic, so both sides
(and a rig driver) can share it.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

NAMESPACE = "/gyropto"

# topics (relative to NAMESPACE unless absolute)
WAVE_ELEVATION = "wave/elevation"  # geometry_msgs/PointStamped, point.z = η [m]
WAVE_DESCRIPTION = "wave/description"  # std_msgs/String (JSON), latched: the sea state
JOINT_STATES = "joint_states"  # sensor_msgs/JointState, measured
GENERATOR_POWER = "generator/power"  # std_msgs/Float64 [W]
CC_COMMAND = "coupling/cc_command"  # std_msgs/Float64 [N m s]
CONTROLLER_ESTIMATE = "controller/estimate"  # sensor_msgs/JointState
SIM_TRUTH = "sim/truth"  # sensor_msgs/JointState, noise-free
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray
CLOCK = "/clock"  # rosgraph_msgs/Clock

# joint names of joint_states and sim/truth, in this order (φ1, φ3, ψ, θ = Nψ, ϑ)
FLOAT_PITCH = "float_pitch"
FLOAT_YAW = "float_yaw"
RING = "ring"
SPIN_AXIS = "spin_axis"
FLYWHEEL = "flywheel"
JOINT_NAMES = (FLOAT_PITCH, FLOAT_YAW, RING, SPIN_AXIS, FLYWHEEL)
# a pseudo-joint of joint_states and sim/truth: effort = the c_c [N m s] applied over the period ending at the
# stamp (position and velocity NaN); a rig that does not report it leaves it out (io/convert.py)
COUPLING = "coupling"

# message types by topic, as "package/msg/Type" (what rosbag2 stores)
TOPIC_TYPES = {
    WAVE_ELEVATION: "geometry_msgs/msg/PointStamped",
    WAVE_DESCRIPTION: "std_msgs/msg/String",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    GENERATOR_POWER: "std_msgs/msg/Float64",
    CC_COMMAND: "std_msgs/msg/Float64",
    CONTROLLER_ESTIMATE: "sensor_msgs/msg/JointState",
    SIM_TRUTH: "sensor_msgs/msg/JointState",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    CLOCK: "rosgraph_msgs/msg/Clock",
}


def absolute(topic: str) -> str:
    """The fully qualified name of a contract topic."""
    return topic if topic.startswith("/") else f"{NAMESPACE}/{topic}"


# QoS (why: docs/interfaces.md). Measurements are offered RELIABLE and taken BEST_EFFORT, so a
# best-effort subscriber matches both a reliable simulator and a best-effort rig driver.
# Publisher depth 1000 (5 s at 200 Hz): a recorder that stalls for a moment loses nothing.
MEASUREMENT_PUBLISH = QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.VOLATILE)
MEASUREMENT_SUBSCRIBE = QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.VOLATILE)
# Commands: RELIABLE; subscribers apply them in order, so the newest wins. Depth 1000, not DESIGN's 1: with
# a shallow writer history a recorder that falls behind under load loses commands (seen at 200 Hz with 1
# and with 10).
COMMAND = QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.VOLATILE)
# The wave stream runs ahead of the clock by its preview horizon: deep enough to hold it.
WAVE_STREAM = QoSProfile(
    depth=4000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.VOLATILE)
# Latched descriptions for late joiners (recorders, dashboards).
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.VOLATILE)
DIAGNOSTICS_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.VOLATILE)
