"""Shared by the bag tests: a contract-typed publisher that counts what it sends, and bag fixtures."""

from __future__ import annotations

import math
import os
import random
import struct
import time
from pathlib import Path

from gyropto_ros.io.processes import interrupt, start, wait_until

# A DDS domain of the bag tests' own, not the one conftest gave this run: a node left over by another
# test of the run (a sim still publishing /gyropto/joint_states) must not land in these bags.
DOMAIN = random.SystemRandom().choice([d for d in range(1, 231) if str(d) != os.environ.get("ROS_DOMAIN_ID")])


ENV = {"ROS_DOMAIN_ID": str(DOMAIN)}  # the environment of the processes the bag tests start


def new_context():
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    return context


def context_in_domain():
    """An rclpy context in the bag tests' domain (a fixture: ``pytest.fixture(name=...)(context_in_domain)``)."""
    import rclpy

    context = new_context()
    yield context
    if context.ok():
        rclpy.shutdown(context=context)


RECORDED = ("joint_states", "generator/power", "coupling/cc_command", "wave/description")


class ContractPublisher:
    """Publishes joint_states (with the coupling entry), generator/power and cc_command at ``rate`` Hz, with the
    contract's QoS,
    plus one latched wave/description; counts each message and keeps what it sent."""

    def __init__(self, node):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64, String

        from gyropto_ros.io import contract

        self.node = node
        self.JointState, self.Float64 = JointState, Float64
        self.pubs = {
            "joint_states": node.create_publisher(JointState, contract.absolute(contract.JOINT_STATES),
                                                  contract.MEASUREMENT_PUBLISH),
            "generator/power": node.create_publisher(Float64, contract.absolute(contract.GENERATOR_POWER),
                                                     contract.MEASUREMENT_PUBLISH),
            "coupling/cc_command": node.create_publisher(Float64, contract.absolute(contract.CC_COMMAND),
                                                         contract.COMMAND),
            "wave/description": node.create_publisher(String, contract.absolute(contract.WAVE_DESCRIPTION),
                                                      contract.LATCHED),
        }
        self.counts = {k: 0 for k in self.pubs}
        self.sent: dict[str, list] = {k: [] for k in self.pubs}
        self.pubs["wave/description"].publish(String(data='{"name": "test sea"}'))
        self.counts["wave/description"] = 1

    def matched(self, topics=None) -> bool:
        return all(self.pubs[t].get_subscription_count() > 0 for t in (topics or self.pubs))

    def run(self, duration: float, rate: float = 200.0):
        from gyropto_ros.io import contract
        from gyropto_ros.io.convert import nanoseconds, set_stamp

        period = 1.0 / rate
        t0 = time.monotonic()
        k = 0
        while k * period < duration:
            target = t0 + k * period
            now = time.monotonic()
            if target > now:
                time.sleep(target - now)
            t = k * period
            js = self.JointState(name=[*contract.JOINT_NAMES, contract.COUPLING],
                                 position=[0.01 * k, 0.0, 0.1 * t, 0.0, 0.0, math.nan],
                                 velocity=[0.0, 0.0, 2.0 + 0.1 * (k % 7), 0.0, 40.0 + k % 5, math.nan],
                                 effort=[0.0] * 5 + [0.5 + 0.001 * k])
            set_stamp(js.header.stamp, nanoseconds(t))
            power = self.Float64(data=100.0 + k)
            cc = self.Float64(data=0.5 + 0.001 * k)
            for name, msg in (("joint_states", js), ("generator/power", power), ("coupling/cc_command", cc)):
                self.pubs[name].publish(msg)
                self.counts[name] += 1
                self.sent[name].append(msg)
            k += 1


def watch_recorder(node) -> dict:
    """The key/values of bag_record's latest /diagnostics status, kept up to date by a subscription of
    ``node`` (the recorder reports its message counts per topic there)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from gyropto_ros.io import contract

    reported = {}

    def on_diag(msg):
        for s in msg.status:
            if s.name.rsplit("/", 1)[-1] == "bag_record":
                reported.update({kv.key: kv.value for kv in s.values})

    node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diag, contract.DIAGNOSTICS_QOS)
    return reported


def record_contract_bag(node, bag: Path, log_dir: Path, duration: float = 2.0, rate: float = 200.0,
                        topics=RECORDED):
    """Record ``duration`` s of ContractPublisher through a bag_record process; returns the publisher
    (its counts and messages), the recorder's exit code and the diagnostics counts it reported."""

    from gyropto_ros.io import contract

    pub = ContractPublisher(node)
    reported = watch_recorder(node)
    patterns = "[" + ", ".join(topics) + "]"
    proc = start("bag_record", "--ros-args", "-p", f"output:={bag}", "-p", f"topics:={patterns}",
                 "-p", "diagnostics_period:=0.2", log_dir=log_dir, env=ENV)
    log = log_dir / "bag_record.log"
    try:
        assert wait_until(pub.matched, 20.0, node), f"bag_record never subscribed; log:\n{log.read_text()}"
        pub.run(duration, rate)
        full = {contract.absolute(t): str(n) for t, n in pub.counts.items()}
        wait_until(lambda: all(reported.get(t) == n for t, n in full.items()), 10.0, node)
        code, _ = interrupt(proc, timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    return pub, code, dict(reported), log.read_text()


# ---- MCAP, read record by record (https://mcap.dev/spec) -----------------------------------------------------
def _string(body: bytes, i: int) -> tuple[str, int]:
    n = struct.unpack_from("<I", body, i)[0]
    return body[i + 4:i + 4 + n].decode(), i + 4 + n


def _map(body: bytes, i: int) -> dict[str, str]:
    n = struct.unpack_from("<I", body, i)[0]
    i, end, out = i + 4, i + 4 + n, {}
    while i < end:
        key, i = _string(body, i)
        out[key], i = _string(body, i)
    return out


def mcap_records(path: Path):
    """(opcode, body) of the file's top-level records; the channels and metadata of the summary among them."""
    data = path.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n", "not an MCAP file"
    pos = 8
    while pos < len(data) - 8:
        op, n = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        yield op, data[pos + 9:pos + 9 + n]
        pos += 9 + n


def mcap_channels(path: Path) -> dict[str, tuple[str, dict[str, str]]]:
    """{topic: (message encoding, metadata)} of the summary's channel records."""
    out = {}
    for op, body in mcap_records(path):
        if op == 0x04:
            topic, i = _string(body, 4)
            encoding, i = _string(body, i)
            out[topic] = (encoding, _map(body, i))
    return out


def mcap_metadata(path: Path) -> dict[str, dict[str, str]]:
    out = {}
    for op, body in mcap_records(path):
        if op == 0x0C:
            name, i = _string(body, 0)
            out[name] = _map(body, i)
    return out
