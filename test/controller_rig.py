"""The test's side of controller_node's contract: a ``Rig`` that publishes joint_states and collects what the
controller says, shared by the controller-node tests."""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from gyropto_ros.io import contract
from gyropto_ros.io.convert import nanoseconds, set_stamp
from gyropto_ros.io.processes import wait_for_node, wait_until

DT = 0.005
SAFE = 0.052  # coupling_cc_safe of config/controller.yaml


class Rig:
    """The test's side of the contract: publishes joint_states, collects what the controller says."""

    def __init__(self, context, joint_names=contract.JOINT_NAMES, command_topic=None, multi=False,
                 watchdog_timeout=None):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.node = Node("test_rig", namespace=contract.NAMESPACE, context=context)
        self.names = list(joint_names)
        self.pub = self.node.create_publisher(JointState, contract.JOINT_STATES, contract.MEASUREMENT_PUBLISH)
        self.commands, self.estimates, self.diagnostics = [], [], []
        self.received, self.published = [], []  # monotonic times of each command's arrival, measurement's sending
        kind = Float64MultiArray if multi else Float64
        self.node.create_subscription(kind, command_topic or contract.CC_COMMAND,
                                      lambda m: self._on_command(m.data[0] if multi else m.data), 100)
        self.node.create_subscription(JointState, contract.CONTROLLER_ESTIMATE, self.estimates.append, 100)
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self.on_diag, 100)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.command_topic = contract.absolute(command_topic or contract.CC_COMMAND)
        self.k = 0
        self.watchdog_timeout = watchdog_timeout  # [s] the controller's, for tests that idle between locksteps
        self.answered = 0  # len(commands) when the last lockstep ended
        self.last_answer = None  # monotonic time the last lockstep of valid measurements ended

    def _on_command(self, value):
        self.commands.append(value)
        self.received.append(time.monotonic())

    def on_diag(self, msg):
        for s in msg.status:
            if s.name.rsplit("/", 1)[-1] == "controller_node":
                self.diagnostics.append((s.level[0] if isinstance(s.level, bytes) else s.level, s.message,
                                         {kv.key: kv.value for kv in s.values}))

    def spin(self, seconds, until=None):
        """Deliver messages until ``until()`` (True) or for ``seconds`` (True if there is no ``until``)."""
        return wait_until(until or (lambda: False), seconds, self.executor) or until is None

    def wait_connected(self, timeout=10.0):
        return self.spin(timeout, lambda: self.pub.get_subscription_count() > 0
                         and self.node.count_publishers(self.command_topic) > 0
                         and self.node.count_publishers(contract.absolute(contract.CONTROLLER_ESTIMATE)) > 0)

    def measurement(self, positions=None):
        t = self.k * DT
        msg = JointState()
        set_stamp(msg.header.stamp, nanoseconds(t))
        msg.name = self.names
        msg.position = positions if positions is not None else [0.01, 0.02, -70.0 * t / 22.54, -70.0 * t, -69.0 * t]
        self.k += 1
        return msg

    def settle(self):
        """Take the command the controller's watchdog owes an idle rig before answers are counted again.

        The controller commands the safe c_c once when no valid measurement arrived for ``watchdog_timeout``.
        Lockstep counts commands: that one, sent at the deadline as a measurement goes out, or still queued here,
        would be taken for the measurement's answer, and each later answer counted against the next measurement
        (the last one arriving after the lockstep ended). So after an idle time of half the timeout or more, with
        no command since the last lockstep, it is waited for: it comes at the deadline."""
        if self.watchdog_timeout is None or self.last_answer is None or len(self.commands) > self.answered:
            return
        if time.monotonic() - self.last_answer < self.watchdog_timeout / 2:
            return
        assert self.spin(self.watchdog_timeout + 2.0, lambda: len(self.commands) > self.answered), (
            f"no watchdog command after {time.monotonic() - self.last_answer:.2f} s without measurements")

    def lockstep(self, n, positions=None):
        """Publish n measurements, each after the command for the previous one arrived (after ``settle``)."""
        self.settle()
        for _ in range(n):
            expected = len(self.commands) + 1
            self.published.append(time.monotonic())
            self.pub.publish(self.measurement(positions))
            assert self.spin(2.0, lambda e=expected: len(self.commands) >= e), (
                f"no command for measurement {self.k} (got {len(self.commands)})")
            assert len(self.commands) == expected, f"measurement {self.k} answered more than once"
        self.answered = len(self.commands)
        if positions is None:  # rejected measurements do not feed the watchdog
            self.last_answer = time.monotonic()

    def close(self):
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()


def seen(context, proc):
    """controller_node is in the graph (watched by an observer of its own: a node spins in one executor)."""
    from rclpy.node import Node

    observer = Node("test_observer", context=context)
    try:
        return wait_for_node(observer, "controller_node", proc=proc)
    finally:
        observer.destroy_node()
