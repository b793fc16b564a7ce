"""bag_play republishes a bag: same messages, same order, original timing (scaled), remapped, and
refuses a broken bag with a one-line error."""

import time

import numpy as np
import pytest
from bag_helpers import ENV, context_in_domain

from gyropto_ros.io.processes import interrupt, start, wait_until

pytestmark = pytest.mark.ros
_bag_context = pytest.fixture(name="bag_context")(context_in_domain)

RATE_HZ = 200.0
DURATION = 2.0  # s
N = int(RATE_HZ * DURATION)
T0 = 1_700_000_000_000_000_000  # ns, an arbitrary wall-clock start


def write_bag(path, n=N, period=1.0 / RATE_HZ):
    """A bag of n joint_states and n generator/power messages, ``period`` apart, power = k."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from gyropto_ros.io import bags, contract

    w = bags.BagWriter(path)
    js_topic, power_topic = contract.absolute(contract.JOINT_STATES), contract.absolute(contract.GENERATOR_POWER)
    w.add_topic(js_topic, "sensor_msgs/msg/JointState", [contract.MEASUREMENT_PUBLISH])
    w.add_topic(power_topic, "std_msgs/msg/Float64", [contract.MEASUREMENT_PUBLISH])
    for k in range(n):
        stamp = T0 + int(round(k * period * 1e9))
        js = JointState(name=list(contract.JOINT_NAMES), position=[float(k)] * 5, velocity=[1.0] * 5,
                        effort=[0.0] * 5)
        w.write(js_topic, stamp, serialize_message(js))
        w.write(power_topic, stamp + 1000, serialize_message(Float64(data=float(k))))
    w.close()
    return path


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp("play") / "bag")


class Receiver:
    def __init__(self, node, topic, msg_class):
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.values, self.times = [], []
        node.create_subscription(msg_class, topic, self.on_msg,
                                 QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))

    def on_msg(self, msg, info):
        # the player's timing is judged by when it published (the DDS source timestamp), not by when this
        # test's own process, starved on a loaded machine, got round to taking the message
        self.times.append(info["source_timestamp"] * 1e-9)
        self.values.append(msg.data if hasattr(msg, "data") else msg.position[0])


def pace(times, period):
    """Seconds of arrival per nominal second, and the timing error of each message about that pace.

    The pace is the Theil-Sen slope (median of pairwise slopes) of arrival against the nominal
    schedule: a stall of the machine delays a run of messages, which then arrive bunched as the player
    catches up with its schedule; the median ignores them where a least-squares fit or the first and
    last arrivals would not.
    """
    arrival = np.asarray(times) - times[0]
    nominal = np.arange(len(arrival)) * period
    i, j = np.triu_indices(len(arrival), k=1)
    slope = float(np.median((arrival[j] - arrival[i]) / (nominal[j] - nominal[i])))
    lag = arrival - slope * nominal
    return slope, np.abs(lag - np.median(lag))  # the constant delivery latency is not the player's timing


def play(bag_context, tmp_path, bag, *params, topic="/gyropto/generator/power", msg_class=None, expect=N):
    from rclpy.node import Node
    from std_msgs.msg import Float64

    node = Node("bag_play_receiver", context=bag_context)
    rx = Receiver(node, topic, msg_class or Float64)
    args = ["--ros-args", "-p", f"bag:={bag}"]
    for p in params:
        args += ["-p", p]
    proc = start("bag_play", *args, log_dir=tmp_path, env=ENV)
    try:
        wait_until(lambda: len(rx.values) >= expect or proc.poll() is not None, 30.0, node)
        wait_until(lambda: proc.poll() is not None, 10.0, node)
        wait_until(lambda: False, 0.3, node)  # anything late
        code = proc.poll()
    finally:
        if proc.poll() is None:
            interrupt(proc)
        node.destroy_node()
    return rx, code, (tmp_path / "bag_play.log").read_text()


def test_replay_delivers_every_message_in_order_with_original_timing(bag_context, tmp_path, bag):
    rx, code, log = play(bag_context, tmp_path, bag)
    assert code == 0, log
    assert rx.values == [float(k) for k in range(N)], log
    slope, jitter = pace(rx.times, 1.0 / RATE_HZ)
    # a shared 2-core machine that stalls for up to ~100 ms (20 of the 400 messages late): pace within
    # 1 %, median timing error within 3 ms, 80 % of the messages within 20 ms
    assert slope == pytest.approx(1.0, abs=0.01), f"pace {slope:.4f}"
    assert np.median(jitter) < 0.003, f"median timing error {np.median(jitter):.4f} s"
    assert np.percentile(jitter, 80) < 0.02, f"80th percentile timing error {np.percentile(jitter, 80):.4f} s"


def test_rate_scales_the_timing(bag_context, tmp_path, bag):
    rx, code, log = play(bag_context, tmp_path, bag, "rate:=4.0")
    assert code == 0, log
    assert len(rx.values) == N
    slope, jitter = pace(rx.times, 1.0 / RATE_HZ)
    # four times as fast; a ~100 ms stall is a fifth of this 0.5 s playback, which the median ignores
    assert slope == pytest.approx(0.25, rel=0.02), f"pace {slope:.4f}"
    assert np.median(jitter) < 0.003, f"median timing error {np.median(jitter):.4f} s"


def test_as_fast_as_possible_with_selection_remap_and_start_offset(bag_context, tmp_path, bag):
    from sensor_msgs.msg import JointState

    offset = 0.5  # s: the first 100 messages are skipped
    rx, code, log = play(bag_context, tmp_path, bag, "as_fast_as_possible:=true", "topics:=[joint_states]",
                         "remap:=['joint_states:=/replayed/joint_states']", f"start_offset:={offset}",
                         topic="/replayed/joint_states", msg_class=JointState, expect=N - 100)
    assert code == 0, log
    assert rx.values == [float(k) for k in range(100, N)], log
    assert rx.times[-1] - rx.times[0] < 0.5 * (N - 100) / RATE_HZ  # well faster than the recorded 1.5 s
    assert "generator/power" not in log.split("played", 1)[-1]


def test_clock_is_published_from_bag_time(bag_context, tmp_path, bag):
    from rosgraph_msgs.msg import Clock

    from gyropto_ros.io import contract
    from gyropto_ros.io.convert import stamp_nanoseconds

    rx = []
    from rclpy.node import Node

    node = Node("clock_receiver", context=bag_context)
    node.create_subscription(Clock, contract.CLOCK, lambda m: rx.append(stamp_nanoseconds(m.clock)),
                             contract.CLOCK_QOS)
    proc = start("bag_play", "--ros-args", "-p", f"bag:={bag}", "-p", "clock:=true", "-p", "rate:=4.0",
                 "-p", "topics:=[generator/power]", log_dir=tmp_path, env=ENV)
    try:
        wait_until(lambda: proc.poll() is not None, 30.0, node)
    finally:
        if proc.poll() is None:
            interrupt(proc)
        node.destroy_node()
    assert proc.returncode == 0
    assert len(rx) > N // 2  # /clock is best served reliable depth 10: most of them arrive
    assert rx == sorted(rx)
    assert rx[-1] == T0 + (N - 1) * 5_000_000 + 1000


def run_play(tmp_path, bag):
    proc = start("bag_play", "--ros-args", "-p", f"bag:={bag}", log_dir=tmp_path, env=ENV)
    code = proc.wait(timeout=30)
    return code, (tmp_path / "bag_play.log").read_text()


def test_truncated_bag_is_a_one_line_error(tmp_path):
    bag = write_bag(tmp_path / "bag", n=50)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    code, log = run_play(tmp_path, bag)
    assert code not in (0, None)
    assert "Traceback" not in log
    fatal = [line for line in log.splitlines() if "[FATAL]" in line]
    assert len(fatal) == 1 and str(bag) in fatal[0] and "truncated" in fatal[0], log


def test_bag_without_metadata_is_a_one_line_error(tmp_path):
    bag = write_bag(tmp_path / "bag", n=10)
    (bag / "metadata.yaml").unlink()
    code, log = run_play(tmp_path, bag)
    assert code not in (0, None)
    assert "Traceback" not in log and "no metadata.yaml" in log, log


def test_bag_of_garbage_is_a_one_line_error(tmp_path):
    bag = write_bag(tmp_path / "bag", n=50)
    mcap = next(bag.glob("*.mcap"))
    mcap.write_bytes(np.random.default_rng(1).integers(0, 256, mcap.stat().st_size, dtype=np.uint8).tobytes())
    code, log = run_play(tmp_path, bag)
    assert code not in (0, None)
    assert "Traceback" not in log
    assert any("[FATAL]" in line and str(bag) in line for line in log.splitlines()), log


def test_handshake_replays_lockstep_into_a_slow_shallow_subscriber_without_loss(bag_context, tmp_path, bag):
    """A controller-like responder (BEST_EFFORT depth 50, 2 ms per message, one reply per joint_states)
    gets every joint_states of an as-fast-as-possible replay, in order, when the player waits for the
    reply to each."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from gyropto_ros.io import contract

    node = Node("responder", namespace=contract.NAMESPACE, context=bag_context)
    reply = node.create_publisher(Float64, contract.CC_COMMAND, contract.COMMAND)
    seen = []

    def on_joint_states(msg):
        time.sleep(0.002)
        seen.append(msg.position[0])
        reply.publish(Float64(data=msg.position[0]))

    node.create_subscription(JointState, contract.JOINT_STATES, on_joint_states, contract.MEASUREMENT_SUBSCRIBE)
    proc = start("bag_play", "--ros-args", "-p", f"bag:={bag}", "-p", "as_fast_as_possible:=true",
                 "-p", "topics:=[joint_states]", "-p", "handshake_topic:=joint_states",
                 "-p", "handshake_reply:=coupling/cc_command", log_dir=tmp_path, env=ENV)
    try:
        wait_until(lambda: proc.poll() is not None, 60.0, node)
        wait_until(lambda: False, 0.2, node)
    finally:
        if proc.poll() is None:
            interrupt(proc)
        node.destroy_node()
    log = (tmp_path / "bag_play.log").read_text()
    assert proc.returncode == 0, log
    assert seen == [float(k) for k in range(N)], log
    assert "0 handshake timeouts" in log, log


def test_in_a_namespace_relative_names_resolve_there(bag_context, tmp_path):
    """``-r __ns:=/rig7``: ``topics:=[generator/power]`` and the remap name /rig7's topics, not /gyropto's."""
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from gyropto_ros.io import bags, contract

    bag = tmp_path / "two_devices"
    w = bags.BagWriter(bag)
    for device in ("/rig7", "/gyropto"):
        w.add_topic(f"{device}/generator/power", "std_msgs/msg/Float64", [contract.MEASUREMENT_PUBLISH])
    for k in range(20):
        w.write("/rig7/generator/power", T0 + k * 10_000_000, serialize_message(Float64(data=float(k))))
        w.write("/gyropto/generator/power", T0 + k * 10_000_000 + 1, serialize_message(Float64(data=-1.0)))
    w.close()
    node = Node("ns_receiver", context=bag_context)
    rx = Receiver(node, "/rig7/replayed", Float64)
    stray = Receiver(node, "/gyropto/replayed", Float64)
    proc = start("bag_play", "--ros-args", "-r", "__ns:=/rig7", "-p", f"bag:={bag}", "-p", "as_fast_as_possible:=true",
                 "-p", "topics:=[generator/power]", "-p", "remap:=['generator/power:=replayed']", log_dir=tmp_path,
                 env=ENV)
    try:
        assert wait_until(lambda: len(rx.values) >= 20 or proc.poll() not in (None, 0), 30.0, spin=node), \
            (tmp_path / "bag_play.log").read_text()
        wait_until(lambda: proc.poll() is not None, 30.0, spin=node)
    finally:
        if proc.poll() is None:
            interrupt(proc)
        node.destroy_node()
    assert proc.returncode == 0, (tmp_path / "bag_play.log").read_text()
    assert rx.values == [float(k) for k in range(20)]
    assert stray.values == []
