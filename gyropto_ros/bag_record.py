"""bag_record: record topics to a rosbag2 bag (version 9, MCAP, offered QoS in the metadata).

Parameters (``config/bag_record.yaml``, schema ``parameters.RECORD``, all read-only, served by the loop):
``output`` (bag folder; refused if it exists), ``topics`` (fnmatch patterns of names; relative names resolve in
the node's namespace; default every topic of its namespace, ``/diagnostics`` and ``/clock``),
``discovery_period`` [s], ``diagnostics_period`` [s]. The contract's topics are subscribed at start-up with the
contract's QoS (their names resolved and remapped as the node's own: ``-r /clock:=/rig1/clock`` records
``/rig1/clock``); other topics as they appear, with a QoS that matches their publishers' offers (a contract
topic is subscribed again if a publisher offers less, e.g. best effort). Raw subscriptions: serialized CDR,
any type. Stamps are the receive time (sim time when ``use_sim_time`` is true). SIGINT closes the bag cleanly.
"""

from __future__ import annotations

import time
from datetime import datetime, timezone

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node

from gyropto_ros import parameters
from gyropto_ros.config import ros_parameters
from gyropto_ros.io import bags, contract
from gyropto_ros.io.node_support import declare, diagnostic_array, run_node, status
from gyropto_ros.io.wait import subscription_pump


class BagRecordNode(Node):
    def __init__(self):
        super().__init__("bag_record", namespace=contract.NAMESPACE)  # -r __ns:=/rig1 moves it
        p = declare(self, ros_parameters(parameters.PARAMETER_FILES["bag_record"], "bag_record"), parameters.RECORD)
        self.namespace = self.get_namespace()
        output = p["output"] or datetime.now(timezone.utc).strftime("gyropto_%Y%m%d_%H%M%S")
        self.patterns = list(p["topics"])
        self.use_sim_time = self.get_parameter("use_sim_time").value
        self.writer = bags.BagWriter(output)
        self.skipped: dict[str, str] = {}  # topic -> why it is not recorded
        self.subscriptions_by_topic = {}  # topic -> (subscription, its QoS)
        self.types: dict[str, str] = {}

        self.diagnostics = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, contract.DIAGNOSTICS_QOS)
        self.discovery_period, self.diagnostics_period = p["discovery_period"], p["diagnostics_period"]
        self.get_logger().info(f"recording {self.patterns} to {self.writer.path}")
        # contract topics are subscribed at once with the contract's QoS: nothing is lost while a node that
        # publishes from its first moment is being discovered
        self.contract_offers = {self.resolve_topic_name(t): contract.publisher_qos(t) for t in contract.TOPICS}
        known = {self.resolve_topic_name(t): msgtype for t, msgtype in contract.TOPIC_TYPES.items()}
        for topic in bags.select_topics(list(known), self.patterns, self.namespace):
            self.subscribe(topic, known[topic], bags.recording_qos([self.contract_offers[topic]]))
        self.discover()

    def subscribe(self, topic: str, msgtype: str, qos) -> None:
        try:
            msg_class = bags.message_class(msgtype)
        except bags.BagError as exc:
            self.skipped[topic] = str(exc)
            self.get_logger().warning(f"not recording {topic}: {exc}")
            return
        old = self.subscriptions_by_topic.pop(topic, None)
        if old is not None:
            self.destroy_subscription(old[0])
        self.types[topic] = msgtype
        sub = self.create_subscription(msg_class, topic, self._writer_for(topic), qos, raw=True)
        self.subscriptions_by_topic[topic] = (sub, qos)
        self.get_logger().info(f"recording {topic} ({msgtype}, {qos.reliability.name}, "
                               f"{qos.durability.name}, depth {qos.depth})")

    def add_to_bag(self, topic: str, publishers) -> bool:
        """The topic's connection in the bag, with the offers of ``publishers`` (the contract's offer
        when none is known yet). False if its type cannot be described."""
        if self.writer.has_topic(topic):
            return True
        contract_offer = [self.contract_offers[topic]] if topic in self.contract_offers else []
        offers = [i.qos_profile for i in publishers] or contract_offer
        type_hash = str(publishers[0].topic_type_hash) if publishers else None
        try:
            self.writer.add_topic(topic, self.types[topic], offers, type_hash)
        except bags.BagError as exc:
            self.skipped[topic] = str(exc)
            self.get_logger().warning(f"not recording {topic}: {exc}")
            return False
        return True

    def discover(self):
        names_types = dict(self.get_topic_names_and_types())
        for topic in bags.select_topics(list(names_types), self.patterns, self.namespace):
            if topic in self.skipped:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: its QoS offer is not known yet
            offers = [i.qos_profile for i in publishers]
            current = self.subscriptions_by_topic.get(topic)
            if current is None:
                self.subscribe(topic, names_types[topic][0], bags.recording_qos(offers))
            elif not bags.matches(current[1], offers):
                # e.g. a best-effort rig driver where the contract says reliable: take what it offers
                self.get_logger().warning(f"{topic}: a publisher offers less than {current[1].reliability.name}/"
                                          f"{current[1].durability.name}: subscribing again to match it")
                self.subscribe(topic, self.types[topic], bags.recording_qos(offers))
            if topic in self.subscriptions_by_topic:
                self.add_to_bag(topic, publishers)

    def _writer_for(self, topic):
        def on_message(data, info):
            if not self.writer.has_topic(topic) and not self.add_to_bag(
                    topic, self.get_publishers_info_by_topic(topic)):
                return
            stamp = self.get_clock().now().nanoseconds if self.use_sim_time else info["received_timestamp"]
            self.writer.write(topic, stamp, data)
        return on_message

    def publish_diagnostics(self):
        counts = self.writer.counts
        values = {"bag": str(self.writer.path), "messages": sum(counts.values()), **counts}
        self.diagnostics.publish(diagnostic_array(self.get_clock().now().to_msg(), [
            status(self.get_fully_qualified_name(), DiagnosticStatus.OK, f"recording {len(counts)} topics",
                   values)]))

    def close(self, reason: str = ""):
        self.writer.close()
        counts = self.writer.counts
        lines = ", ".join(f"{t}: {n}" for t, n in counts.items())
        self.get_logger().info(f"closed {self.writer.path}: {sum(counts.values())} messages ({lines})")


def spin(node: BagRecordNode, stop) -> None:
    """The recorder's loop: discovery and diagnostics when due, otherwise wait on the subscriptions and
    drain every queued message (``io.wait.SubscriptionPump``, rebuilt when a topic is subscribed): a call of
    rclpy's executor costs several times the writing of a message, and that decides how far the recorder
    falls behind on a shared machine (docs/benchmarks.md, "Bag recorder")."""
    pump, subs = None, None
    next_discovery = next_diagnostics = time.monotonic()
    while True:
        now = time.monotonic()
        if now >= next_discovery:
            node.discover()
            next_discovery = now + node.discovery_period
        if now >= next_diagnostics:
            node.publish_diagnostics()
            next_diagnostics = now + node.diagnostics_period
        if tuple(node.subscriptions) != subs:  # subscribed to a new topic (or the time source's /clock)
            subs = tuple(node.subscriptions)
            pump = subscription_pump(node, subs, stop=stop)
        pump.spin_once(max(0.0, min(next_discovery, next_diagnostics) - time.monotonic()))


def main(args=None):
    return run_node(BagRecordNode, args, spin=spin)


if __name__ == "__main__":
    raise SystemExit(main())
