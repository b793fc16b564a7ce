"""Message ↔ core conversions of the topic contract, written once: stamps (seconds, nanoseconds), and the
joint_states layout.

``joint_states`` (sensor_msgs/JointState) carries the five joints of the contract by name, in any order, and
optionally a pseudo-joint ``coupling`` whose ``effort`` is the c_c [N m s] the coupling applied over the
period that ends at ``header.stamp`` (the way a ros2_control joint_state_broadcaster maps a custom state
interface onto a joint's effort). Pairing the report with its measurement in one message makes it exact.
"""

from __future__ import annotations

import math
from typing import Sequence

NS = 1_000_000_000


def stamp_seconds(stamp) -> float:
    """A builtin_interfaces/Time as seconds [s] (float: 0.24 µs resolution at wall-clock magnitudes)."""
    return stamp.sec + 1e-9 * stamp.nanosec


def stamp_nanoseconds(stamp) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * NS + stamp.nanosec


def nanoseconds(seconds: float) -> int:
    """Seconds [s] as integer nanoseconds (rounded)."""
    return int(round(seconds * 1e9))


def set_stamp(stamp, ns: int) -> None:
    """Set a builtin_interfaces/Time in place (a message's ``header.stamp``, a Clock's ``clock``) to ``ns``
    integer nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(ns, NS)


def time_msg(seconds: float):
    """Seconds [s] as a builtin_interfaces/Time (rounded to the nanosecond)."""
    from builtin_interfaces.msg import Time

    ns = nanoseconds(seconds)
    return Time(sec=ns // NS, nanosec=ns % NS)


def now_seconds(node) -> float:
    """The node's clock (ROS time: sim time when ``use_sim_time``) now, in seconds [s]."""
    return node.get_clock().now().nanoseconds * 1e-9


def joint_positions(msg, names: Sequence[str]) -> list[float]:
    """The positions [rad] of ``names`` in that order (NaN where a name is missing or the message is
    malformed: the controller rejects and names it)."""
    if len(msg.name) != len(msg.position):
        return [math.nan] * len(names)
    by_name = dict(zip(msg.name, msg.position, strict=True))
    return [float(by_name.get(n, math.nan)) for n in names]


def joint_effort(msg, name: str) -> float | None:
    """The effort of joint ``name``, or None when the message has no such joint (or no effort for it)."""
    if not name or len(msg.effort) != len(msg.name):
        return None
    for n, value in zip(msg.name, msg.effort, strict=True):
        if n == name:
            return float(value)
    return None


def fill_sample(measured, truth, sample) -> None:
    """Fill the simulator's ``joint_states`` (``measured``) and ``sim/truth`` JointState messages, reused from
    period to period and named ``[*JOINT_NAMES, COUPLING]``, from one ``sim.SimSample``: the stamp, the
    positions and velocities of the contract's joints, their efforts, and the coupling entry (position and
    velocity NaN, effort the c_c applied over the period that ends at the stamp)."""
    stamp = time_msg(sample.time)
    effort = sample.effort.tolist() + [sample.coupling_cc]
    nan = [math.nan]
    for msg, positions, velocities in ((measured, sample.measured_positions, sample.measured_velocities),
                                       (truth, sample.positions, sample.velocities)):
        msg.header.stamp = stamp
        msg.position, msg.velocity, msg.effort = positions.tolist() + nan, velocities.tolist() + nan, effort
