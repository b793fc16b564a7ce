"""The topic contract for ROS: the names and table of ``gyropto_ros/contract.py``, with its QoS as rclpy
profiles. Every node, the recorder and the tests take a topic's type and QoS from here.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from gyropto_ros import contract as _pure
from gyropto_ros.contract import (  # noqa: F401 - the names, joints and table, re-exported for ROS code
    CC_COMMAND,
    CLOCK,
    CONTROLLER_ESTIMATE,
    COUPLING,
    DEFAULT_NAMESPACE,
    DIAGNOSTICS,
    ESTIMATE_NAMES,
    FLOAT_PITCH,
    FLOAT_YAW,
    FLYWHEEL,
    FLYWHEEL_INDEX,
    GENERATOR_POWER,
    JOINT_NAMES,
    JOINT_STATES,
    RING,
    SIM_TRUTH,
    SPIN_AXIS,
    SPIN_AXIS_INDEX,
    TOPICS,
    WAVE_DESCRIPTION,
    WAVE_ELEVATION,
    Qos,
    resolve,
)

NAMESPACE = "/" + DEFAULT_NAMESPACE  # where the nodes start unless a launch or ``-r __ns:=`` moves them


def profile(q: Qos) -> QoSProfile:
    """The rclpy QoSProfile of a contract ``Qos``."""
    return QoSProfile(
        depth=q.depth, history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if q.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if q.latched else DurabilityPolicy.VOLATILE)


MEASUREMENT_PUBLISH = profile(_pure.MEASUREMENT_PUBLISH)
MEASUREMENT_SUBSCRIBE = profile(_pure.MEASUREMENT_SUBSCRIBE)
COMMAND = profile(_pure.COMMAND)
WAVE_STREAM = profile(_pure.WAVE_STREAM)
LATCHED = profile(_pure.LATCHED)
CLOCK_QOS = profile(_pure.CLOCK_QOS)
DIAGNOSTICS_QOS = profile(_pure.DIAGNOSTICS_QOS)


def publisher_qos(topic: str) -> QoSProfile:
    """What publishers of contract topic ``topic`` offer."""
    return profile(TOPICS[topic].publish)


def subscriber_qos(topic: str) -> QoSProfile:
    """What subscribers of contract topic ``topic`` request."""
    return profile(TOPICS[topic].subscribe)


TOPIC_TYPES = {name: t.type for name, t in TOPICS.items()}  # message type by topic (what rosbag2 stores)


def absolute(topic: str, namespace: str = NAMESPACE) -> str:
    """The fully qualified name of a contract topic in ``namespace`` (default ``/gyropto``)."""
    return resolve(topic, namespace)
