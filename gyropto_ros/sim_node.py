"""sim_node: the GyroPTO model on ROS 2, driven by the wave topic, in lockstep or in real time.

A thin shell over ``gyropto_ros.sim.SimCore`` (docs/simulator.md): parameters (defaults from
``config/sim.yaml`` and the device file) → ``SimConfig`` → ``build_core`` → subscriptions that hand η samples
and ``c_c`` commands to the core → a loop owned by the main thread that integrates one control period at a
time and publishes ``joint_states`` (measured, with the applied c_c as the ``coupling`` entry), ``sim/truth``,
``generator/power`` and ``/clock``; ``/diagnostics`` every ``diagnostics_period`` from the same loop. No
callback ever waits for another message; the loop's ``spin_once`` is ``io.wait.SubscriptionPump`` (one reused wait set).
"""

from __future__ import annotations

import gc
import os
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from gyropto_ros.io import contract
from gyropto_ros.parameters import SIM
from gyropto_ros.io.convert import fill_sample, stamp_seconds, time_msg
from gyropto_ros.io.node_support import declare, log_at, publish_status, run_node
from gyropto_ros.io.wait import subscription_pump
from gyropto_ros.sim import NODE_KEY, SimConfig, build_core, parameter_defaults

BUSY_WAIT = 3e-4  # s: real time spins the last bit before a deadline instead of sleeping through it
FIRST_WAVE_CLOCK_PERIOD = 0.5  # s wall: /clock is re-sent while waiting for the first η sample
FLUSH = 0.3  # s wall: spin before exiting at the end of `duration`, so reliable messages get out
ACK_TIMEOUT = 10.0  # s wall: at most this long for reliable subscribers to acknowledge everything


class SimNode(Node):
    def __init__(self):
        super().__init__("sim_node", namespace=contract.NAMESPACE)
        # parameters → the pure core (read once: all read-only; the loop answers the parameter services)
        device_file = declare(self, {"device_file": parameter_defaults()["device_file"]}, SIM)["device_file"]
        values = declare(self, {k: v for k, v in parameter_defaults(device_file).items() if k != "device_file"},
                         SIM)
        self.config = SimConfig.from_parameters(dict(values, device_file=device_file),
                                                source=f"sim_node parameters ({NODE_KEY} of config/sim.yaml)")
        self.core = build_core(self.config)

        # publishers
        pub = contract.publisher_qos
        self._pub_joint_states = self.create_publisher(JointState, contract.JOINT_STATES, pub(contract.JOINT_STATES))
        self._pub_truth = self.create_publisher(JointState, contract.SIM_TRUTH, pub(contract.SIM_TRUTH))
        self._pub_power = self.create_publisher(Float64, contract.GENERATOR_POWER, pub(contract.GENERATOR_POWER))
        self._pub_clock = self.create_publisher(Clock, contract.CLOCK, pub(contract.CLOCK))
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, pub(contract.DIAGNOSTICS))
        # subscriptions: callbacks only hand the value to the core
        self._subscriptions = [
            self.create_subscription(PointStamped, contract.WAVE_ELEVATION, self._on_wave,
                                     contract.subscriber_qos(contract.WAVE_ELEVATION)),
            self.create_subscription(Float64, contract.CC_COMMAND, self._on_command,
                                     contract.subscriber_qos(contract.CC_COMMAND)),
        ]
        self._next_diagnostics = time.monotonic()  # published from the loop (no timer to wait on)
        self._last_level = 0
        self._pump = None  # the loop's spin_once (io/wait.py), made by ``run`` with the stop request
        self._measured_msg = JointState(name=[*contract.JOINT_NAMES, contract.COUPLING])
        self._truth_msg = JointState(name=[*contract.JOINT_NAMES, contract.COUPLING])
        self.get_logger().info(
            f"{self.config.mode}, {self.config.control_rate:g} Hz, {self.config.dof}-DOF, "
            f"c_c in [{self.config.coupling_cc_min:g}, {self.config.coupling_cc_max:g}] N m s, "
            f"device {self.core.model.device.source}; waiting for {self.resolve_topic_name(contract.WAVE_ELEVATION)}")

    # ---- callbacks -------------------------------------------------------------------------------------
    def _on_wave(self, msg: PointStamped) -> None:
        self.core.on_wave_sample(stamp_seconds(msg.header.stamp), msg.point.z)

    def _on_command(self, msg: Float64) -> None:
        self.core.on_command(msg.data)

    def publish_diagnostics(self) -> None:
        level, message, values = self.core.diagnostics()
        if level != self._last_level:  # a change of level is logged once, each way
            log_at(self.get_logger(), ("info", "warning", "error")[level], f"status: {message}")
            self._last_level = level
        publish_status(self, self._pub_diagnostics, level, message, values)

    # ---- publishing --------------------------------------------------------------------------------------
    def publish_clock(self) -> None:
        self._pub_clock.publish(Clock(clock=time_msg(self.core.time)))

    def publish_sample(self) -> None:
        s = self.core.sample()
        m, tr = self._measured_msg, self._truth_msg
        fill_sample(m, tr, s)
        self._pub_joint_states.publish(m)  # first: the others go out while the controller computes its reply
        self._pub_clock.publish(Clock(clock=m.header.stamp))
        self._pub_truth.publish(tr)
        self._pub_power.publish(Float64(data=s.generator_power))

    # ---- waiting -----------------------------------------------------------------------------------------
    def _spin(self, timeout: float) -> None:
        now = time.monotonic()
        if now >= self._next_diagnostics:
            self._next_diagnostics = now + self.config.diagnostics_period
            self.publish_diagnostics()
        self._pump.spin_once(timeout)

    def _spin_until(self, done, timeout: float) -> bool:
        """spin_once until ``done()`` or ``timeout`` [s wall] passes; True if done."""
        deadline = time.monotonic() + timeout
        while not done():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self._spin(min(remaining, 0.1))
        return True

    def _wait_for_first_wave(self) -> None:
        """Wait (as long as it takes, SIGINT still works) for the first η sample; /clock re-sent meanwhile."""
        while not self.core.waves_started:
            self.publish_clock()
            self._spin_until(lambda: self.core.waves_started, FIRST_WAVE_CLOCK_PERIOD)

    def _sleep_until(self, deadline: float) -> None:
        while deadline - time.monotonic() > BUSY_WAIT:
            self._spin(deadline - time.monotonic() - BUSY_WAIT)
        while time.monotonic() < deadline:
            pass

    # ---- the loops -----------------------------------------------------------------------------------------
    def run(self, stop=None) -> None:
        """The simulation, to ``duration``; SIGINT/SIGTERM/SIGHUP (``stop``) end it between periods."""
        self._pump = subscription_pump(self, self._subscriptions, stop=stop)
        self._wait_for_first_wave()
        self.core.warm_up()
        # Everything built so far (numpy, scipy, numba, the model) moves out of the collector's sight: a full
        # collection over it would miss a burst of real-time periods (docs/simulator.md)
        gc.collect()
        gc.freeze()
        if not self._spin_until(self.core.waves_ready, self.config.wave_timeout):
            self.core.note_wave_stall()
        if self.config.mode == "lockstep":
            self._run_lockstep()
        else:
            self._run_real_time()
        self._spin_until(lambda: False, FLUSH / 2)  # late replies are counted in the last diagnostics
        self.publish_diagnostics()
        self._spin_until(lambda: False, FLUSH / 2)
        self.wait_until_delivered()
        self.get_logger().info(f"duration {self.config.duration:g} s reached: done")

    def wait_until_delivered(self, timeout: float = ACK_TIMEOUT) -> None:
        """Before exiting: every reliable subscriber (a recorder that fell behind) has acknowledged every
        message, or ``timeout`` [s wall] passed (said in the log)."""
        deadline = time.monotonic() + timeout
        for pub in self.publishers:
            remaining = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(seconds=remaining)):
                self.get_logger().warn(f"{pub.topic_name}: not every message acknowledged within {timeout:g} s")

    def _run_lockstep(self) -> None:
        core, cfg = self.core, self.config
        while True:
            if core.wait_for_waves and not core.waves_ready():
                if not self._spin_until(core.waves_ready, cfg.wave_timeout):
                    core.note_wave_stall()
            self.publish_sample()
            if core.finished:
                return
            if core.wait_for_command:
                if not self._spin_until(lambda: core.command_arrived, cfg.command_timeout):
                    core.note_command_timeout()
            else:
                self._spin(0.0)
            core.step()

    def _raise_priority(self) -> None:
        priority = self.config.real_time_priority
        if priority:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            except (OSError, AttributeError) as exc:
                self.get_logger().warning(f"real_time_priority = {priority}: SCHED_FIFO refused ({exc}); "
                                          "running at normal priority")

    def _run_real_time(self) -> None:
        core = self.core
        self._raise_priority()
        start = time.monotonic()
        self.publish_sample()
        while not core.finished:
            core.step()
            deadline = start + core.time
            self._sleep_until(deadline)
            core.note_lateness(time.monotonic() - deadline)
            if not core.waves_ready():
                core.note_wave_stall()
            self.publish_sample()


def main(args=None):
    return run_node(SimNode, args, spin=lambda node, stop: node.run(stop))


if __name__ == "__main__":
    raise SystemExit(main())
