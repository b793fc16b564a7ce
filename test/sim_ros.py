"""Test-side ROS nodes for the simulator tests: a wave feeder (the wave_node protocol: η samples at stamps
k/rate up to clock + horizon on each /clock), a trivial responder (one cc_command per joint_states), and a
recorder of everything the simulator publishes. All spin in one background executor thread."""

from __future__ import annotations

import math
import threading
import time
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from gyropto_ros.io import contract
from gyropto_ros.io.convert import stamp_seconds, time_msg


class WaveFeeder(Node):
    """Publishes ``eta(t)`` at stamps k/rate up to clock + horizon on each /clock; ``override(k)`` may return a
    value to send instead (NaN, absurd); nothing is sent beyond ``stop_at`` [s] (a stall)."""

    def __init__(self, context, eta: Callable[[float], float], rate=50.0, horizon=8.0, stop_at=math.inf,
                 override: Callable[[int], float | None] | None = None):
        super().__init__("test_wave_feeder", namespace=contract.NAMESPACE, context=context)
        self.eta, self.rate, self.horizon, self.stop_at, self.override = eta, rate, horizon, stop_at, override
        self.next_k = 0
        self.sent = 0
        self.ready: Callable[[], bool] = lambda: True  # gate: publish only once the others are matched
        self._pub = self.create_publisher(PointStamped, contract.WAVE_ELEVATION, contract.WAVE_STREAM)
        self.create_subscription(Clock, contract.CLOCK, self._on_clock, contract.CLOCK_QOS)

    def _on_clock(self, msg: Clock) -> None:
        if not self.ready():
            return  # the sim re-sends /clock while it waits for the first sample
        until = min(stamp_seconds(msg.clock) + self.horizon, self.stop_at)
        while self.next_k / self.rate <= until + 1e-9:
            k = self.next_k
            value = self.override(k) if self.override else None
            m = PointStamped()
            m.header.stamp = time_msg(k / self.rate)
            m.point.z = float(self.eta(k / self.rate) if value is None else value)
            self._pub.publish(m)
            self.next_k += 1
            self.sent += 1


class Responder(Node):
    """Answers each joint_states with one cc_command ``command(stamp)`` (the controller's pairing); no reply
    when ``command`` returns None (a dead controller). ``sent``: (stamp answered [s], value, wall clock time of
    the publication [s]) of every reply."""

    def __init__(self, context, command: Callable[[float], float] = lambda t: 0.052):
        super().__init__("test_responder", namespace=contract.NAMESPACE, context=context)
        self.command = command
        self.replies = 0
        self.sent: list[tuple[float, float, float]] = []
        self._pub = self.create_publisher(Float64, contract.CC_COMMAND, contract.COMMAND)
        self.create_subscription(JointState, contract.JOINT_STATES, self._on_joint_states,
                                 contract.MEASUREMENT_SUBSCRIBE)

    def _on_joint_states(self, msg: JointState) -> None:
        stamp = stamp_seconds(msg.header.stamp)
        value = self.command(stamp)
        if value is None:
            return
        self.sent.append((stamp, float(value), time.time()))
        self._pub.publish(Float64(data=float(value)))
        self.replies += 1


class Recorder(Node):
    """Keeps what the simulator publishes: (stamp, positions, velocities, efforts) of joint_states and
    sim/truth (the coupling entry's effort is the applied c_c), the last diagnostics values (dict), /clock
    stamps; ``truth_published``: when the sim published each sim/truth row (the DDS source timestamp, wall
    clock [s]: not when this process, perhaps starved, took it)."""

    def __init__(self, context):
        super().__init__("test_recorder", namespace=contract.NAMESPACE, context=context)
        self.joint_states: list[tuple] = []
        self.truth: list[tuple] = []
        self.truth_published: list[float] = []
        self.power: list[float] = []
        self.diagnostics: list[tuple[int, str, dict]] = []
        self.clock: list[float] = []
        reliable = contract.MEASUREMENT_PUBLISH  # reliable: nothing lost between two local processes
        self.create_subscription(JointState, contract.JOINT_STATES, lambda m: self.joint_states.append(_row(m)),
                                 reliable)
        self.create_subscription(JointState, contract.SIM_TRUTH, self._on_truth, reliable)
        self.create_subscription(Float64, contract.GENERATOR_POWER, lambda m: self.power.append(m.data), reliable)
        self.create_subscription(Clock, contract.CLOCK, lambda m: self.clock.append(stamp_seconds(m.clock)),
                                 contract.CLOCK_QOS)
        self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics,
                                 contract.DIAGNOSTICS_QOS)

    @property
    def cc_applied(self) -> list[float]:
        """The c_c applied over the period ending at each joint_states stamp (its ``coupling`` entry)."""
        i = len(contract.JOINT_NAMES)  # the coupling entry follows the five joints
        return [row[3][i] for row in self.joint_states]

    def _on_truth(self, msg: JointState, info) -> None:
        self.truth.append(_row(msg))
        self.truth_published.append(info["source_timestamp"] * 1e-9)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.rsplit("/", 1)[-1] == "sim_node":
                self.diagnostics.append((s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message,
                                         {kv.key: kv.value for kv in s.values}))

    def last_diagnostics(self) -> dict:
        return self.diagnostics[-1][2] if self.diagnostics else {}


def _row(m: JointState) -> tuple:
    """(stamp, positions, velocities of the five joints; efforts with the coupling entry's c_c last)."""
    n = len(contract.JOINT_NAMES)
    return (stamp_seconds(m.header.stamp), tuple(m.position[:n]), tuple(m.velocity[:n]), tuple(m.effort))


class Spinner:
    """Spins ``nodes`` in a background thread until ``stop()``."""

    def __init__(self, context, *nodes):
        self.executor = SingleThreadedExecutor(context=context)
        for n in nodes:
            self.executor.add_node(n)
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop:
            self.executor.spin_once(timeout_sec=0.05)

    def stop(self):
        self._stop = True
        self._thread.join(timeout=2.0)
        self.executor.shutdown()
