"""controller_node: the slip estimator and semi-active c_c law on ROS 2 (a managed lifecycle node).

Reads top to bottom: parameters → build the pure ``Controller`` → subscriptions → callbacks that call it →
publishers. It knows only the topic contract (``gyropto_ros.io.contract``), never the simulator's code, so it
faces the physical rig unchanged. Topics, the estimate's layout and the parameters: docs/interfaces.md;
the law: docs/control.md.

- ``joint_states`` callback: one measurement → ``Controller.on_measurement`` → exactly one command on
  ``coupling/cc_command`` (std_msgs/Float64, or Float64MultiArray for ros2_control) and one estimate.
  Rejected measurements are answered too (the held command), so replies pair with measurements in order.
- A low-rate timer on the node's clock runs the watchdog (stale → safe c_c at once, said on /diagnostics);
  /diagnostics go out once a second on the steady clock (and at once on every event). The node's clock is the wall
  clock on a rig and sim time with ``use_sim_time``: a lockstep simulator that pauses between periods
  (waiting for this very command) then never looks stale, so repeated runs stay deterministic.
- Lifecycle: configure builds the controller, activate starts answering; deactivate publishes the safe c_c.
  ``autostart`` (default true) configures and activates at start-up so that ``ros2 run`` alone works.
- Core parameters can be changed at run time; each change is validated (ControllerConfig) and rejected
  with the reason when out of range. Node-shell parameters are fixed after start-up.
"""

from __future__ import annotations

import gc
import importlib
import math

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from gyropto_ros.config import ConfigError
from gyropto_ros.control import Controller, ControllerConfig
from gyropto_ros.control.config import COMMAND_OUTPUTS, NODE_PARAMETERS, node_parameters
from gyropto_ros.io import contract
from gyropto_ros.io.node_support import (
    declare,
    destroy_lifecycle_state_machine,
    diagnostic_array,
    run_node,
    status,
)

Float64 = importlib.import_module("std_msgs.msg").Float64
Float64MultiArray = importlib.import_module("std_msgs.msg").Float64MultiArray
JointState = importlib.import_module("sensor_msgs.msg").JointState
DiagnosticArray = importlib.import_module("diagnostic_msgs.msg").DiagnosticArray
DiagnosticStatus = importlib.import_module("diagnostic_msgs.msg").DiagnosticStatus

# names of the estimate message (controller/estimate): velocity = estimate [rad/s], effort = variance [rad²/s²]
ESTIMATE_NAMES = (contract.SPIN_AXIS, contract.FLYWHEEL, "slip")
DIAGNOSTICS_PERIOD = 1.0  # [s]


def _validate_node_parameters(values: dict, where: str) -> None:
    names = values["joint_names"]
    if not (isinstance(names, (list, tuple)) and len(names) == len(contract.JOINT_NAMES)
            and all(isinstance(n, str) and n for n in names) and len(set(names)) == len(names)):
        raise ConfigError(f"joint_names = {list(names) if isinstance(names, (list, tuple)) else names!r}{where}: "
                          f"must be {len(contract.JOINT_NAMES)} distinct names for "
                          f"{', '.join(contract.JOINT_NAMES)} (in that order)")
    if values["command_output"] not in COMMAND_OUTPUTS:
        raise ConfigError(f"command_output = {values['command_output']!r}{where}: must be one of "
                          f"{', '.join(COMMAND_OUTPUTS)}")
    for key in ("watchdog_period", "safe_ack_timeout"):
        value = values[key]
        if not (isinstance(value, float) and math.isfinite(value) and value > 0):
            raise ConfigError(f"{key} = {value!r}{where}: must be > 0 s")


class ControllerNode(LifecycleNode):
    def __init__(self):
        super().__init__("controller_node", namespace=contract.NAMESPACE)
        # -- parameters: defaults from config/controller.yaml, overridden by --params-file / -p
        defaults = {**NODE_PARAMETERS, **node_parameters()}
        self.params = declare(self, defaults)
        self.where = f" (parameter of {self.get_fully_qualified_name()})"
        _validate_node_parameters(self.params, self.where)
        self.config = ControllerConfig.from_mapping(self.params, f"parameters of {self.get_fully_qualified_name()}")
        self.joint_names = list(self.params["joint_names"])
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)  # for the diagnostics period only
        self.controller: Controller | None = None
        self.active = False
        self.cc_applied: float | None = None
        self.last_diagnostics = 0.0
        self.pub_command = self.pub_estimate = self.pub_diagnostics = None
        self.subs = []
        self.timer = self.diagnostics_timer = None
        self.add_on_set_parameters_callback(self.on_set_parameters)
        if self.params["autostart"]:
            self.trigger_configure()
            self.trigger_activate()
        gc.freeze()  # the start-up objects out of the collector's way: no long gen-2 pause per callback

    # -- lifecycle -----------------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        self.controller = Controller(self.config)
        if self.params["command_output"] == "float64":
            self.command_type = Float64
        else:
            self.command_type = Float64MultiArray
        topic = self.params["command_topic"] or contract.CC_COMMAND
        self.pub_command = self.create_lifecycle_publisher(self.command_type, topic, contract.COMMAND)
        self.pub_estimate = self.create_lifecycle_publisher(JointState, contract.CONTROLLER_ESTIMATE,
                                                            contract.MEASUREMENT_PUBLISH)
        self.pub_diagnostics = self.create_lifecycle_publisher(DiagnosticArray, contract.DIAGNOSTICS,
                                                               contract.DIAGNOSTICS_QOS)
        self.subs = [
            self.create_subscription(JointState, contract.JOINT_STATES, self.on_joint_states,
                                     contract.MEASUREMENT_SUBSCRIBE),
            self.create_subscription(Float64, contract.CC_APPLIED, self.on_cc_applied,
                                     contract.MEASUREMENT_SUBSCRIBE),
        ]
        self.timer = self.create_timer(self.params["watchdog_period"], self.on_timer, autostart=False)
        # diagnostics on the steady clock: they keep coming (with the final counters) when sim time stops
        self.diagnostics_timer = self.create_timer(DIAGNOSTICS_PERIOD, self.on_diagnostics_timer,
                                                   clock=self.steady, autostart=False)
        self.get_logger().info(f"configured: command on {self.pub_command.topic_name} "
                               f"({self.params['command_output']}), joints {self.joint_names}")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        result = super().on_activate(state)
        self.active = True
        self.timer.reset()
        self.diagnostics_timer.reset()
        return result

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.active = False
        self.timer.cancel()
        self.diagnostics_timer.cancel()
        self.command_safe("deactivated")  # publishers are still active here
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._destroy_entities()
        self.controller = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        if self.active:
            self.active = False
            self.command_safe("lifecycle shutdown")
        self._destroy_entities()
        return TransitionCallbackReturn.SUCCESS

    def _destroy_entities(self):
        for sub in self.subs:
            self.destroy_subscription(sub)
        self.subs = []
        for timer in (self.timer, self.diagnostics_timer):
            if timer is not None:
                self.destroy_timer(timer)
        self.timer = self.diagnostics_timer = None
        for pub in (self.pub_command, self.pub_estimate, self.pub_diagnostics):
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
        self.pub_command = self.pub_estimate = self.pub_diagnostics = None

    def destroy_node(self) -> None:
        super().destroy_node()
        destroy_lifecycle_state_machine(self)

    def close(self, reason: str) -> None:
        """Called by run_node on every exit (signal, error), while the context is still valid: an active
        controller leaves the coupling at the safe value, delivered. An inactive one already did so when it
        was deactivated."""
        if self.active:
            self.active = False
            self.command_safe(f"exit ({reason})")

    def command_safe(self, why: str) -> bool:
        """Publish the safe c_c and wait until every reliable subscriber acknowledged it, at most
        ``safe_ack_timeout`` s; says so in the log and on /diagnostics. True when delivered."""
        cc = self.config.coupling_cc_safe
        self.publish_command(cc)
        readers = self.pub_command.get_subscription_count()
        timeout = self.params["safe_ack_timeout"]
        delivered = readers > 0 and self.pub_command.wait_for_all_acked(Duration(seconds=timeout))
        if delivered:
            text, level = f"{why}: safe c_c {cc:g} N m s commanded, acknowledged by {readers} subscriber(s)", "info"
        elif readers == 0:
            text, level = f"{why}: safe c_c {cc:g} N m s commanded, but no subscriber is listening", "warning"
        else:
            text, level = (f"{why}: safe c_c {cc:g} N m s commanded, NOT acknowledged within {timeout:g} s by "
                           f"{readers} subscriber(s)"), "error"
        getattr(self.get_logger(), level)(text)
        self.publish_diagnostics(text, force_level=DiagnosticStatus.ERROR if level == "error"
                                 else DiagnosticStatus.WARN)
        return delivered

    # -- parameters at run time ----------------------------------------------------------------------
    def on_set_parameters(self, params) -> SetParametersResult:
        changes = {}
        for p in params:
            if p.name in NODE_PARAMETERS:
                return SetParametersResult(successful=False, reason=(
                    f"{p.name} is fixed after start-up (restart the node to change it)"))
            if p.name in ControllerConfig.keys():
                changes[p.name] = p.value
        if not changes:
            return SetParametersResult(successful=True)
        try:
            config = self.config.replace(f"parameters of {self.get_fully_qualified_name()}", **changes)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.config = config
        if self.controller is not None:
            self.controller.reconfigure(config)
        self.get_logger().info(f"parameters changed: {changes}")
        return SetParametersResult(successful=True)

    # -- callbacks -----------------------------------------------------------------------------------
    def on_cc_applied(self, msg) -> None:
        self.cc_applied = msg.data

    def on_joint_states(self, msg) -> None:
        if not self.active:
            return
        if len(msg.name) == len(msg.position):
            by_name = dict(zip(msg.name, msg.position, strict=True))
            positions = [by_name.get(n, math.nan) for n in self.joint_names]
        else:  # malformed: the controller rejects and counts it
            positions = [math.nan] * len(self.joint_names)
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        arrival = self.get_clock().now().nanoseconds * 1e-9
        if self.sim_time:
            # The node's sim clock follows /clock, which rclpy's TimeSource takes best effort (depth 1): late or
            # lost /clock samples leave it behind the measurements (seen: 7+ periods in lockstep), and a stale
            # arrival time made the watchdog fire mid-run. A measurement cannot arrive before its own stamp.
            arrival = max(arrival, stamp)
        applied = self.controller.command if self.cc_applied is None else self.cc_applied
        out = self.controller.on_measurement(stamp, positions, applied, arrival)
        self.publish_command(out.coupling_cc)
        self.publish_estimate(msg.header.stamp, out)
        if out.diagnostics["note"] or not out.accepted:
            self.publish_diagnostics(out.diagnostics["note"] or "measurement rejected", out.diagnostics)

    def on_timer(self) -> None:
        if not self.active:
            return
        out = self.controller.on_timer(self.get_clock().now().nanoseconds * 1e-9)
        if out is not None:
            self.publish_command(out.coupling_cc)
            self.publish_diagnostics(out.diagnostics["note"], out.diagnostics)
            self.get_logger().warn(out.diagnostics["note"])

    def on_diagnostics_timer(self) -> None:
        if self.active:
            self.publish_diagnostics("")

    # -- publishers ----------------------------------------------------------------------------------
    def publish_command(self, cc: float) -> None:
        if self.command_type is Float64:
            self.pub_command.publish(Float64(data=float(cc)))
        else:
            self.pub_command.publish(Float64MultiArray(data=[float(cc)]))

    def publish_estimate(self, stamp, out) -> None:
        e = out.estimate
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = list(ESTIMATE_NAMES)
        msg.position = [math.nan] * 3
        msg.velocity = [e.spin_axis_speed, e.flywheel_speed, e.slip]
        msg.effort = [e.spin_axis_speed_variance, e.flywheel_speed_variance, e.slip_variance]
        self.pub_estimate.publish(msg)

    def publish_diagnostics(self, message: str, values: dict | None = None, force_level=None) -> None:
        c = self.controller
        values = dict(values) if values is not None else (c._output(True, "").diagnostics if c else {})
        self.last_diagnostics = self.steady.now().nanoseconds * 1e-9
        mode = values.get("mode", "")
        if force_level is not None:
            level = force_level
        elif values.get("watchdog") == "stale":
            level = DiagnosticStatus.STALE
        elif mode == "rejected" or mode.startswith("holding") or values.get("watchdog") == "waiting":
            level = DiagnosticStatus.WARN
        else:
            level = DiagnosticStatus.OK
        text = message or mode or "ok"
        s = status(f"{self.get_name()}: controller", level, text, values)
        self.pub_diagnostics.publish(diagnostic_array(self.get_clock().now().to_msg(), [s]))


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
