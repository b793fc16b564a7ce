"""controller_node: the slip estimator and semi-active c_c law on ROS 2 (a managed lifecycle node).

Reads top to bottom: parameters → build the pure ``Controller`` → subscriptions → callbacks that call it →
publishers. It knows only the topic contract (``gyropto_ros.io.contract``), never the simulator's code (its sea or
its state), so it faces the physical rig unchanged. The predictive mode has a model of the device of its own
(``plan_device_file``, built at configure) and takes the wave preview from ``wave/elevation`` when it comes; its
choices (~0.1 s of compute each) run on a thread of their own, so the measurement path keeps its pace.
Topics, the estimate's layout and the parameters: docs/interfaces.md; the law: docs/control.md.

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
import math
import time
from concurrent.futures import ThreadPoolExecutor

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from gyropto_ros.config import ConfigError
from gyropto_ros.control import Controller, ControllerConfig
from gyropto_ros.control.config import node_parameters
from gyropto_ros import levels, parameters
from gyropto_ros.io import contract
from gyropto_ros.io.convert import joint_effort, joint_positions, now_seconds, stamp_seconds
from gyropto_ros.io.node_support import (
    declare,
    destroy_lifecycle_state_machine,
    log_at,
    publish_status,
    run_node,
)


DIAGNOSTICS_PERIOD = 1.0  # [s]
WATCHDOG_SLACK = 1e-4  # [s] a watchdog firing this close to its deadline judges it (timer granularity)


def _validate_node_parameters(values: dict, where: str) -> None:
    """What the schema (ranges, choices, lengths) cannot say: the joint names are distinct, the coupling entry is
    none of them."""
    names = values["joint_names"]
    if not (all(isinstance(n, str) and n for n in names) and len(set(names)) == len(names)):
        raise ConfigError(f"joint_names = {list(names)}{where}: must be {len(contract.JOINT_NAMES)} distinct names "
                          f"for {', '.join(contract.JOINT_NAMES)} (in that order)")
    if values["cc_applied_joint"] in names:
        raise ConfigError(f"cc_applied_joint = {values['cc_applied_joint']!r}{where}: must not be one of "
                          "joint_names")


class ControllerNode(LifecycleNode):
    def __init__(self):
        super().__init__("controller_node", namespace=contract.NAMESPACE)
        # -- parameters: defaults from config/controller.yaml, overridden by --params-file / -p
        self.params = declare(self, node_parameters(), parameters.CONTROLLER)
        self.where = f" (parameter of {self.get_fully_qualified_name()})"
        _validate_node_parameters(self.params, self.where)
        self.config = ControllerConfig.from_mapping(self.params, f"parameters of {self.get_fully_qualified_name()}")
        self.joint_names = list(self.params["joint_names"])
        self.plan_model = self._plan_model()  # a bad device file stops the start, as any bad parameter does
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)  # for the diagnostics period only
        self.controller: Controller | None = None
        self.plan_executor: ThreadPoolExecutor | None = None
        self.active = False
        self.last_mode = None  # the controller mode last logged (a change is logged once each way)
        self.pub_command = self.pub_estimate = None
        self.subs = []
        self.timer = None
        # diagnostics are not a lifecycle publisher: an unconfigured or inactive controller says so too
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS,
                                                     contract.publisher_qos(contract.DIAGNOSTICS))
        # on the steady clock: they keep coming (with the final counters) when sim time stops
        self.diagnostics_timer = self.create_timer(DIAGNOSTICS_PERIOD, self.on_diagnostics_timer, clock=self.steady)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        if self.params["autostart"]:
            self.trigger_configure()
            self.trigger_activate()
        gc.freeze()  # the start-up objects out of the collector's way: no long gen-2 pause per callback

    # -- lifecycle -----------------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        plan_model = self.plan_model
        if plan_model is not None and self.plan_executor is None:
            # the predictive choices are evaluated on a thread of their own: the measurement path never waits for
            # one on the wall clock; under sim time it does when one is late, so that the commands do not depend
            # on the machine's speed (the run is then the batch twin's)
            self.plan_executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="predictive_choice")
        self.controller = Controller(self.config, plan_model=plan_model, plan_executor=self.plan_executor,
                                     plan_wait=self.sim_time)
        if self.params["command_output"] == "float64":
            self.command_type = Float64
        else:
            self.command_type = Float64MultiArray
        topic = self.params["command_topic"] or contract.CC_COMMAND
        self.pub_command = self.create_lifecycle_publisher(self.command_type, topic,
                                                           contract.publisher_qos(contract.CC_COMMAND))
        self.pub_estimate = self.create_lifecycle_publisher(JointState, contract.CONTROLLER_ESTIMATE,
                                                            contract.publisher_qos(contract.CONTROLLER_ESTIMATE))
        self.subs = [self.create_subscription(JointState, contract.JOINT_STATES, self.on_joint_states,
                                              contract.subscriber_qos(contract.JOINT_STATES))]
        if plan_model is not None:  # the predictive mode's wave preview: optional, the law runs on without it
            self.subs.append(self.create_subscription(PointStamped, contract.WAVE_ELEVATION, self.on_wave,
                                                      contract.subscriber_qos(contract.WAVE_ELEVATION)))
        # the watchdog: a timer on the node's clock (wall on a rig, sim time under use_sim_time) that, each time it
        # fires, re-arms itself for the moment the measurements would go stale (on_timer)
        self.timer = self.create_timer(self.config.watchdog_timeout, self.on_timer, autostart=False)
        reported = self.params["cc_applied_joint"]
        self.get_logger().info(
            f"configured: command on {self.pub_command.topic_name} ({self.params['command_output']}), joints "
            f"{self.joint_names}, applied c_c from " + (f"joint_states '{reported}'" if reported else
                                                         "its own commands (cc_applied_joint is empty)")
            + f", stamps from {'header.stamp' if self.params['stamp_source'] == 'header' else 'arrival'}")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        result = super().on_activate(state)
        self.active = True
        self.timer.reset()
        return result

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.active = False
        self.timer.cancel()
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

    def _stop_choices(self) -> None:
        if self.plan_executor is not None:  # a choice under way finishes (≤ 0.2 s), unused
            self.plan_executor.shutdown(wait=False, cancel_futures=True)
            self.plan_executor = None

    def _destroy_entities(self):
        self._stop_choices()
        for sub in self.subs:
            self.destroy_subscription(sub)
        self.subs = []
        if self.timer is not None:
            self.destroy_timer(self.timer)
        self.timer = None
        for pub in (self.pub_command, self.pub_estimate):
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
        self.pub_command = self.pub_estimate = None

    def destroy_node(self) -> None:
        self._stop_choices()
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
        cc = self.controller.hold_safe(now_seconds(self), why)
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
        log_at(self.get_logger(), level, text)
        self.publish_diagnostics(text, force_level=DiagnosticStatus.ERROR if level == "error"
                                 else DiagnosticStatus.WARN)
        return delivered

    # -- parameters at run time ----------------------------------------------------------------------
    def on_set_parameters(self, params) -> SetParametersResult:
        # read-only ones (the node shell's) and values out of range are refused by rclpy from the descriptors
        changes = {p.name: p.value for p in params if p.name in ControllerConfig.keys()}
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

    def _plan_model(self):
        """The predictive mode's model of the device (``plan_device_file``; "" = no predictive mode), its
        kernels compiled here rather than in the first choice."""
        name = self.params["plan_device_file"]
        if not name:
            return None
        from gyropto_ros.control.predict import compile_kernels
        from gyropto_ros.model.plant import build_plant

        try:
            model = build_plant(name, dof=4).model
        except (OSError, ValueError) as e:  # a ConfigError names the file and the key already
            raise ConfigError(f"plan_device_file = {name!r}{self.where}: {e}") from e
        t0 = time.perf_counter()
        compile_kernels(model)
        self.get_logger().info(f"predictive mode: the model of {name}, its kernels ready in "
                               f"{time.perf_counter() - t0:.1f} s (compiled the first time on a machine, "
                               "then loaded from numba's cache)")
        return model

    # -- callbacks -----------------------------------------------------------------------------------
    def on_wave(self, msg) -> None:
        if self.active:
            self.controller.on_wave_sample(stamp_seconds(msg.header.stamp), msg.point.z)

    def on_joint_states(self, msg) -> None:
        if not self.active:
            return
        positions = joint_positions(msg, self.joint_names)
        applied = joint_effort(msg, self.params["cc_applied_joint"])
        arrival = now_seconds(self)
        if self.params["stamp_source"] == "arrival":
            stamp = arrival
        else:
            stamp = stamp_seconds(msg.header.stamp)
            if self.sim_time:
                # On sim time a measurement's time is its stamp. The node's clock follows /clock, which rclpy's
                # TimeSource takes best effort (depth 1): it lags the measurements (by 7+ periods in lockstep),
                # and it leads them once a lockstep sim has gone on after a command timeout. Neither says more
                # than the stamp, and with the stamp the commands depend on the measurements alone: a bag
                # replayed into a fresh controller gives them bit for bit. The watchdog still ticks on the clock.
                arrival = stamp
        out = self.controller.on_measurement(stamp, positions, applied, arrival)
        self.publish_command(out.coupling_cc)
        self.publish_estimate(msg.header.stamp, out)
        if out.diagnostics["note"]:
            self.publish_diagnostics(out.diagnostics["note"])

    def on_timer(self) -> None:
        """The watchdog. Re-armed for the deadline (last accepted arrival + watchdog_timeout) rather than reset by
        every measurement, which would cost a wake-up per measurement: this fires a few times per timeout and still
        finds the deadline to the scheduler's precision."""
        if not self.active:
            return
        now = now_seconds(self)
        remaining = self.controller.watchdog.remaining(now)
        if remaining is not None and remaining > WATCHDOG_SLACK:
            self._arm_watchdog(remaining)
            return
        out = self.controller.on_timer(now + max(remaining or 0.0, 0.0))  # at the deadline (within the slack)
        self._arm_watchdog(self.config.watchdog_timeout)
        if out is not None:
            self.publish_command(out.coupling_cc)
            self.publish_diagnostics(out.diagnostics["note"])

    def _arm_watchdog(self, seconds: float) -> None:
        self.timer.timer_period_ns = max(int(seconds * 1e9), 1)
        self.timer.reset()

    def on_diagnostics_timer(self) -> None:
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
        msg.name = list(contract.ESTIMATE_NAMES)
        msg.position = [math.nan] * 4
        msg.velocity = [e.spin_axis_speed, e.flywheel_speed, e.slip, math.nan]
        msg.effort = [e.spin_axis_speed_variance, e.flywheel_speed_variance, e.slip_variance, out.coupling_cc]
        self.pub_estimate.publish(msg)

    def _lifecycle_state(self) -> str:
        machine = getattr(self, "_state_machine", None)  # rclpy's LifecycleNode keeps its state there
        return machine.current_state[1] if machine is not None else "inactive"

    def publish_diagnostics(self, note: str, force_level=None) -> None:
        """The controller's status (level, message naming the command sent, values: all decided in the core),
        with ``note`` (an event) in front; a change of mode is logged once, each way."""
        c = self.controller
        if c is None:
            level, message, values = DiagnosticStatus.WARN, "unconfigured: not commanding", {}
        else:
            level, message, values = c.diagnostics()
            if note and note in message:
                note = ""  # the event is the mode's reason: the message says it once
            if not self.active:
                level, message = DiagnosticStatus.WARN, f"{self._lifecycle_state()}: not commanding"
            elif c.mode != self.last_mode:
                log_at(self.get_logger(), levels.LOG[level], f"{note + ': ' if note else ''}{message}")
                self.last_mode = c.mode
        if note:
            message = f"{note}; {message}"
        if force_level is not None:
            level = force_level
        publish_status(self, self.pub_diagnostics, level, message, values)


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
