"""wave_node: publishes a sea state's free-surface elevation η on ``wave/elevation``, ahead of the clock.

Parameters (docs/interfaces.md, "wave_node"; defaults in config/wave.yaml) → the pure source
(``waves.load_sea_state`` or ``waves.MeasuredRecord``) and ``waves.SampleStream`` → on each /clock
(``clock: sim``, in the simulator's lockstep and real time alike) or timer tick (``clock: wall``) the stream
says which samples to publish → publishers:
``geometry_msgs/PointStamped`` (``point.z`` = η [m], positive up, at the float reference point;
``header.stamp`` = the time the sample applies), the latched JSON description, /diagnostics.
"""

from __future__ import annotations

import json

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import String

from gyropto_ros.config import ConfigError, config_path, ros_parameters
from gyropto_ros.io import contract
from gyropto_ros.io.convert import set_stamp, stamp_nanoseconds
from gyropto_ros.io.node_support import declare, publish_status, run_node
from gyropto_ros.parameters import WAVE
from gyropto_ros.waves import MeasuredRecord, load_sea_state
from gyropto_ros.waves.stream import NS, SampleStream

def _check(values: dict, where: str) -> None:
    """What the schema (parameters.WAVE) cannot say: the preview burst fits the wave stream's queue."""
    depth = contract.WAVE_STREAM.depth
    rate = values["sample_rate"]
    burst = (values["preview_horizon"] + values["history"]) * rate
    if burst > depth:
        raise ConfigError(
            f"preview_horizon = {values['preview_horizon']} s (with history = {values['history']} s) at "
            f"sample_rate = {rate} Hz in {where}: {burst:.0f} samples in flight exceed the wave stream's "
            f"queue depth {depth}: must be (preview_horizon + history) * sample_rate <= {depth}")


def build_source(values: dict):
    """The pure source of η: the measured record if ``record_csv`` is set, else the preset."""
    if values["record_csv"]:
        try:
            return MeasuredRecord.from_csv(config_path(values["record_csv"]), sample_rate=values["sample_rate"],
                                           method=values["record_method"])
        except ConfigError as exc:
            raise ConfigError(f"parameter record_csv = {values['record_csv']!r}: {exc}") from exc
    try:
        return load_sea_state(values["preset"], seed=None if values["seed"] < 0 else values["seed"])
    except ConfigError as exc:
        raise ConfigError(f"parameter preset = {values['preset']!r}: {exc}") from exc


class WaveNode(Node):
    def __init__(self):
        super().__init__("wave_node", namespace=contract.NAMESPACE)
        # parameters (defaults: config/wave.yaml) → the pure objects
        self.values = declare(self, ros_parameters("wave.yaml", "wave_node"), WAVE)
        _check(self.values, f"parameters of {self.get_fully_qualified_name()}")
        self.source = build_source(self.values)
        # one parameter decides the clock: "sim" follows the simulator's /clock, in lockstep and in real time
        self.sim_time = self.values["clock"] == "sim"
        if self.get_parameter("use_sim_time").value != self.sim_time:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, self.sim_time)])
        origin_ns = 0
        if not self.sim_time:  # sea time 0 = start-up, on a whole second of the wall clock
            origin_ns = (self.get_clock().now().nanoseconds // NS) * NS
        self.stream = SampleStream(self.source, self.values["sample_rate"], self.values["preview_horizon"],
                                   history=self.values["history"], start_time=self.values["start_time"],
                                   origin_ns=origin_ns)
        self.last_event = "started"
        self.level = DiagnosticStatus.OK

        # publishers
        pub = contract.publisher_qos
        self.elevation_pub = self.create_publisher(PointStamped, contract.WAVE_ELEVATION, pub(contract.WAVE_ELEVATION))
        self.description_pub = self.create_publisher(String, contract.WAVE_DESCRIPTION, pub(contract.WAVE_DESCRIPTION))
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, pub(contract.DIAGNOSTICS))
        self.description_pub.publish(String(data=json.dumps(self.describe())))

        # The stream starts (up to start + preview_horizon, before any /clock) once its consumer listens:
        # wave/elevation is VOLATILE, so samples sent before a subscription matched would be lost to it.
        self.started = False
        self.resent = 0
        self.last_clock_ns: int | None = None
        self.served_clock_ns: int | None = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.start_timer = self.create_timer(0.01, self.start_when_heard, clock=steady)

        # subscriptions / timers → callbacks
        if self.sim_time:
            self._follow_time_source()
        else:
            self.create_timer(self.values["wall_clock_period"], self.on_wall_tick)
        self.create_timer(self.values["diagnostics_period"], self.publish_diagnostics, clock=steady)
        self.get_logger().info(
            f"{self.source.name}: {self.values['sample_rate']:g} Hz, preview {self.values['preview_horizon']:g} s, "
            f"{'sim time (/clock)' if self.sim_time else 'wall clock'}")

    def _follow_time_source(self) -> None:
        """Take /clock once, reliably. With use_sim_time rclpy's TimeSource subscribes to /clock itself (best
        effort, depth 1: it falls behind in lockstep), and taking every /clock twice costs CPU, so its
        subscription is replaced by ours (``CLOCK_QOS``, reliable), which sets the node's clock as the
        TimeSource would (``ROSClock.set_ros_time_override``)."""
        for sub in list(self.subscriptions):
            if sub.topic_name == contract.CLOCK:
                self.destroy_subscription(sub)
        self.create_subscription(ClockMsg, contract.CLOCK, self.on_clock, contract.subscriber_qos(contract.CLOCK))

    def describe(self) -> dict:
        return {**self.source.describe(), "sample_rate": self.values["sample_rate"],
                "preview_horizon": self.values["preview_horizon"], "history": self.values["history"],
                "time_origin": self.stream.origin_ns * 1e-9, "frame_id": self.values["frame_id"],
                "clock": "sim" if self.sim_time else "wall"}

    # callbacks
    def heard(self) -> bool:
        """Enough subscriptions matched; if ``wait_for_node`` is set, that node's subscription is in the graph
        and every compatible subscription the graph shows has matched (the graph can run ahead of matching)."""
        matched = self.elevation_pub.get_subscription_count()
        if matched < self.values["wait_for_subscribers"]:
            return False
        name = self.values["wait_for_node"]
        if not name:
            return True
        readers = self.get_subscriptions_info_by_topic(self.elevation_pub.topic_name)
        compatible = [r for r in readers if r.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL]
        return any(r.node_name == name for r in readers) and matched >= len(compatible)

    def start_when_heard(self) -> None:
        if not self.heard():
            return
        self.started = True
        self.destroy_timer(self.start_timer)
        self.get_logger().info(f"stream starts: {self.elevation_pub.get_subscription_count()} subscriber(s)")
        if self.sim_time:
            self.publish_up_to(self.stream.start_ns if self.last_clock_ns is None else self.last_clock_ns)
        else:
            self.on_wall_tick()

    def on_clock(self, msg: ClockMsg) -> None:
        now_ns = stamp_nanoseconds(msg.clock)
        self.get_clock().set_ros_time_override(Time.from_msg(msg.clock))  # as rclpy's TimeSource does
        repeated = now_ns == self.served_clock_ns  # the same /clock message value twice in a row, both served
        self.last_clock_ns = now_ns
        if not self.started:
            return
        self.served_clock_ns = now_ns
        if repeated:  # the simulator re-sends /clock only while it waits for its first sample: it missed them
            self.publish(self.stream.window(now_ns))
            self.resent += 1
        self.publish_up_to(now_ns)

    def on_wall_tick(self) -> None:
        if self.started:
            self.publish_up_to(self.get_clock().now().nanoseconds)

    def publish_up_to(self, now_ns: int) -> None:
        self.publish(self.stream.update(now_ns))

    def publish(self, batch) -> None:
        frame = self.values["frame_id"]
        for stamp_ns, eta in zip(batch.stamps.tolist(), batch.elevation.tolist(), strict=True):
            msg = PointStamped()
            set_stamp(msg.header.stamp, stamp_ns)
            msg.header.frame_id = frame
            msg.point.z = eta
            self.elevation_pub.publish(msg)
        if batch.event:
            self.last_event = batch.event
            self.level = DiagnosticStatus.WARN
            self.get_logger().warning(batch.event)
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        last = self.stream.last_stamp_ns
        now = self.stream.last_now_ns
        values = {
            "source": self.source.name, "published": self.stream.published, "restarts": self.stream.restarts,
            "last_stamp": "none" if last is None else f"{last * 1e-9:.9f}",
            "clock": "none" if now is None else f"{now * 1e-9:.9f}",
            "lead": "none" if last is None or now is None else f"{(last - now) * 1e-9:.6f}",
            "ended": self.stream.ended,
            "subscribers": self.elevation_pub.get_subscription_count(), "windows_resent": self.resent,
        }
        message = self.last_event if self.started else (
            f"waiting for {self.values['wait_for_subscribers']} subscriber(s) of "
            f"{self.elevation_pub.topic_name}"
            + (f" including {self.values['wait_for_node']}" if self.values["wait_for_node"] else ""))
        publish_status(self, self.diagnostics_pub, self.level, message, values)


def main(args=None):
    return run_node(WaveNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
