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

    def __init__(self, context, joint_names=contract.JOINT_NAMES, command_topic=None, multi=False):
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

    def lockstep(self, n, positions=None):
        """Publish n measurements, each after the command for the previous one arrived."""
        for _ in range(n):
            expected = len(self.commands) + 1
            self.published.append(time.monotonic())
            self.pub.publish(self.measurement(positions))
            assert self.spin(2.0, lambda e=expected: len(self.commands) >= e), (
                f"no command for measurement {self.k} (got {len(self.commands)})")
            assert len(self.commands) == expected, f"measurement {self.k} answered more than once"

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
