"""bag_play: publish a rosbag2 bag's messages (serialized, any type) with their recorded QoS.

Parameters (``config/bag_play.yaml``, schema ``parameters.PLAY``; names relative to the node's namespace, as
a topic name is: ``-r __ns:=/rig1`` plays ``joint_states`` of the bag's ``/rig1``):
- ``bag``: the bag folder (required).
- ``rate``: time scale of the original timing (2.0 = twice as fast); ``as_fast_as_possible``: no
  timing. DDS has no flow control a player can use (a reliable writer's "all acknowledged" waits for a
  heartbeat, ~3 s across processes, and an ack does not mean the reader's callback took it), so a
  subscriber needs a queue as deep as the bag, or use the handshake below, which is flow control.
- ``start_offset`` [s] from the bag's start; ``topics``: fnmatch patterns of the topics to play
  (relative ones resolve in the node's namespace; ``/*``, the default, is every topic); ``remap``:
  ``["from:=to", ...]``.
- ``clock``: publish ``/clock`` from the bag's stamps (the recorded ``/clock`` is then not replayed).
- ``wait_for_subscribers`` [s]: before playing, wait up to this long until every played topic has a
  subscriber (0: do not wait); then ``delay`` [s] more, so the subscribers' side of discovery settles
  too (without it the first reliable samples arrive in a late burst).
- ``handshake_topic``, ``handshake_reply``, ``handshake_timeout`` [s]: lockstep replay; after each message
  on ``handshake_topic`` (its name in the bag, before remapping) wait for one message on
  ``handshake_reply`` (a controller's command). Any message on the reply topic counts, so the replying
  node must not publish on its own meanwhile (a controller's watchdog: give it a long timeout).
  ``handshake_output``: a bag folder to record every reply in (the player's reliable reader sees each
  one; a command publisher of depth 1 may overwrite replies before a slower third reader takes them).
Exits 0 when the bag is played; an unreadable bag is a one-line error and exit code ≠ 0.
"""

from __future__ import annotations

import sys
import time

from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from gyropto_ros import parameters
from gyropto_ros.config import ConfigError, ros_parameters
from gyropto_ros.io import bags, contract
from gyropto_ros.io.convert import set_stamp
from gyropto_ros.io.node_support import declare, run_node

EXIT_BAG_ERROR = 3


class BagPlayNode(Node):
    def __init__(self):
        super().__init__("bag_play", namespace=contract.NAMESPACE)
        p = declare(self, ros_parameters(parameters.PARAMETER_FILES["bag_play"], "bag_play"), parameters.PLAY)
        if not p["bag"]:
            raise ConfigError("parameter 'bag' of bag_play: required (the bag folder to play)")
        namespace = self.get_namespace()
        self.p = p
        self.remaps = bags.parse_remaps(p["remap"], namespace)
        info = bags.bag_info(p["bag"])  # unreadable or corrupt bag: BagError, a refusal to start
        self.played = bags.select_topics(list(info.topics), p["topics"], namespace)
        if p["clock"]:
            self.played = [t for t in self.played if t != contract.CLOCK]
        if not self.played:
            raise ConfigError(f"bag {info.path}: none of its topics {sorted(info.topics)} match {p['topics']}")
        self.publishers_by_topic = {}
        for topic in self.played:
            t = info.topics[topic]
            self.publishers_by_topic[topic] = self.create_publisher(
                bags.message_class(t.msgtype), self.remaps.get(topic, topic), bags.playback_qos(t.offered_qos))
        self.clock = self.create_publisher(Clock, contract.CLOCK, contract.CLOCK_QOS) if p["clock"] else None
        self.handshake_topic = contract.absolute(p["handshake_topic"], namespace) if p["handshake_topic"] else ""
        self.replies = 0
        self.reply_writer = None
        if self.handshake_topic:
            if not p["handshake_reply"]:
                raise ConfigError("handshake_reply of bag_play: required with handshake_topic (the reply topic)")
            reply = contract.absolute(p["handshake_reply"], namespace)
            reply_type = info.topics[reply].msgtype if reply in info.topics else self._graph_type(reply)
            reply_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            if p["handshake_output"]:
                self.reply_writer = bags.BagWriter(p["handshake_output"])
                self.reply_writer.add_topic(reply, reply_type, [reply_qos])
                self.reply_topic = reply
            self.create_subscription(bags.message_class(reply_type), reply, self._on_reply, reply_qos, raw=True)
        self.counts = {t: 0 for t in self.played}
        self.handshake_timeouts = 0
        self.executor_ = SingleThreadedExecutor(context=self.context)
        self.executor_.add_node(self)
        self.stop = None  # the process's StopRequest (set by ``spin``): SIGINT/SIGTERM/SIGHUP end the playback
        pace = "as fast as possible" if p["as_fast_as_possible"] else f"rate {p['rate']}"
        self.get_logger().info(f"playing {self.played} of {info.path} ({pace})")

    def _graph_type(self, topic: str, timeout: float = 10.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            types = dict(self.get_topic_names_and_types()).get(topic)
            if types:
                return types[0]
            time.sleep(0.05)
        raise ConfigError(f"handshake_reply {topic} of bag_play: not in the bag and nobody offers it")

    def _on_reply(self, data, info):
        self.replies += 1
        if self.reply_writer is not None:
            self.reply_writer.write(self.reply_topic, info["received_timestamp"], data)

    def close(self, reason: str = ""):
        if self.reply_writer is not None:
            self.reply_writer.close()

    def _spin_once(self, timeout: float) -> None:
        """One executor turn; raises StopRequested after SIGINT/SIGTERM/SIGHUP (at most 50 ms late)."""
        self.executor_.spin_once(timeout_sec=min(timeout, 0.05))
        if self.stop is not None:
            self.stop.check()

    def _spin_for(self, seconds: float) -> None:
        """Serve callbacks for ``seconds`` of wall time (at least once)."""
        end = time.monotonic() + seconds
        while True:
            self._spin_once(max(0.0, end - time.monotonic()))
            if time.monotonic() >= end:
                return

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self.p["wait_for_subscribers"]
        while time.monotonic() < deadline and self.context.ok():
            if all(pub.get_subscription_count() > 0 for pub in self.publishers_by_topic.values()):
                return
            self._spin_for(0.02)

    def _handshake(self, before: int) -> None:
        deadline = time.monotonic() + self.p["handshake_timeout"]
        while self.replies <= before and time.monotonic() < deadline:
            self._spin_once(0.01)
        if self.replies <= before:
            self.handshake_timeouts += 1

    def play(self) -> None:
        afap = self.p["as_fast_as_possible"]
        self._wait_for_subscribers()
        self._spin_for(self.p["delay"])
        t0_wall = time.monotonic()
        first = None
        last_clock = -1
        for topic, _, stamp, data in bags.read_messages(self.p["bag"], self.played, self.p["start_offset"]):
            if not self.context.ok():
                return
            if first is None:  # the clock starts at the first message: opening the bag takes time
                first, t0_wall = stamp, time.monotonic()
            if not afap:
                wait = t0_wall + (stamp - first) * 1e-9 / self.p["rate"] - time.monotonic()
                if wait > 0:
                    self._spin_for(wait)
            if self.clock is not None and stamp > last_clock:
                clock = Clock()
                set_stamp(clock.clock, stamp)
                self.clock.publish(clock)
                last_clock = stamp
            pub = self.publishers_by_topic[topic]
            before = self.replies
            pub.publish(data)
            self.counts[topic] += 1
            if topic == self.handshake_topic:
                self._handshake(before)
        self._spin_for(0.2)  # let the last reliable samples go out before the publishers are destroyed
        total = sum(self.counts.values())
        self.get_logger().info(
            f"played {total} messages in {time.monotonic() - t0_wall:.3f} s "
            f"({', '.join(f'{t}: {n}' for t, n in self.counts.items())})"
            + (f"; {self.handshake_timeouts} handshake timeouts" if self.handshake_topic else ""))


def spin(node: BagPlayNode, stop) -> None:
    node.stop = stop
    try:
        node.play()
    except bags.BagError as exc:
        print(f"[FATAL] {exc}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_BAG_ERROR) from None
    except ExternalShutdownException:
        pass


def main(args=None):
    return run_node(BagPlayNode, args, spin=spin)


if __name__ == "__main__":
    raise SystemExit(main())
