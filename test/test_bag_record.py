"""bag_record writes plain rosbag2 (version 9, MCAP, QoS) and loses nothing at 200 Hz."""

import pytest
import yaml
from bag_helpers import ENV, RECORDED, context_in_domain, mcap_channels, new_context, record_contract_bag

from gyropto_ros.io.processes import interrupt, start, wait_until

pytestmark = pytest.mark.ros
_bag_context = pytest.fixture(name="bag_context")(context_in_domain)

DURATION = 3.0  # s at 200 Hz: 600 messages per measurement topic


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One recording shared by the tests of this module (a process start costs seconds)."""
    import rclpy
    from rclpy.node import Node

    tmp = tmp_path_factory.mktemp("rec")
    context = new_context()
    node = Node("bag_test_publisher", context=context)
    try:
        pub, code, reported, log = record_contract_bag(node, tmp / "bag", tmp, duration=DURATION)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    return tmp / "bag", pub, code, reported, log


def test_recorder_exits_zero_on_sigint_with_complete_metadata(recorded):
    bag, _, code, _, log = recorded
    assert code == 0, log
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] and (bag / meta["relative_file_paths"][0]).is_file()
    assert meta["message_count"] == sum(t["message_count"] for t in meta["topics_with_message_count"])


def test_every_published_message_is_in_the_bag(recorded):
    from gyropto_ros.io import bags, contract

    bag, pub, _, reported, log = recorded
    info = bags.bag_info(bag)
    counts = {name: t.count for name, t in info.topics.items()}
    expected = {contract.absolute(t): n for t, n in pub.counts.items()}
    assert pub.counts["joint_states"] == int(DURATION * 200)
    assert counts == expected, log
    # the recorder's own diagnostics said the same before it closed
    assert {t: int(reported[t]) for t in expected} == expected


def test_metadata_holds_the_publishers_offered_qos(recorded):
    from rosbags.interfaces import QosDurability, QosReliability

    from gyropto_ros.io import bags, contract

    info = bags.bag_info(recorded[0])
    js = info.topics[contract.absolute(contract.JOINT_STATES)].offered_qos
    assert len(js) == 1
    assert js[0].reliability == QosReliability.RELIABLE
    # discovery carries no history/depth (DDS does not announce it): rosbag2 records it as unknown too
    latched = info.topics[contract.absolute(contract.WAVE_DESCRIPTION)].offered_qos
    assert latched[0].durability == QosDurability.TRANSIENT_LOCAL
    raw = yaml.safe_load((recorded[0] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for t in raw["topics_with_message_count"]:
        assert t["topic_metadata"]["offered_qos_profiles"], t
        assert t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")


def test_bag_reads_back_with_rosbags_anyreader_in_order_and_equal(recorded):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from gyropto_ros.io import contract

    bag, pub, _, _, _ = recorded
    power_topic = contract.absolute(contract.GENERATOR_POWER)
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == power_topic]
        values = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages(connections=conns)]
        js_conns = [c for c in reader.connections if c.topic == contract.absolute(contract.JOINT_STATES)]
        first = reader.deserialize(next(reader.messages(connections=js_conns))[2], js_conns[0].msgtype)
    assert values == [m.data for m in pub.sent["generator/power"]]
    assert list(first.name) == [*contract.JOINT_NAMES, contract.COUPLING]
    assert first.velocity[2] == pytest.approx(pub.sent["joint_states"][0].velocity[2], abs=1e-12)


def test_recorder_refuses_to_overwrite_an_existing_bag(recorded, tmp_path):
    bag = recorded[0]
    before = (bag / "metadata.yaml").read_bytes()
    proc = start("bag_record", "--ros-args", "-p", f"output:={bag}", log_dir=tmp_path, env=ENV)
    try:
        code = proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            interrupt(proc)
    log = (tmp_path / "bag_record.log").read_text()
    assert code != 0
    assert "exists already" in log and "Traceback" not in log, log
    assert (bag / "metadata.yaml").read_bytes() == before


def test_recorded_topics_follow_the_topics_parameter(recorded):
    from gyropto_ros.io import bags, contract

    info = bags.bag_info(recorded[0])
    assert set(info.topics) == {contract.absolute(t) for t in RECORDED}


def test_default_topics_are_the_gyropto_namespace_diagnostics_and_clock(bag_context, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from gyropto_ros.io import bags, contract

    node = Node("default_topics_publisher", context=bag_context)
    pubs = {
        "/gyropto/generator/power": node.create_publisher(Float64, "/gyropto/generator/power",
                                                          contract.MEASUREMENT_PUBLISH),
        "/gyropto/some/new/topic": node.create_publisher(Float64, "/gyropto/some/new/topic",
                                                         contract.MEASUREMENT_PUBLISH),
        "/elsewhere/power": node.create_publisher(Float64, "/elsewhere/power", contract.MEASUREMENT_PUBLISH),
    }
    diag = node.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, contract.DIAGNOSTICS_QOS)
    bag = tmp_path / "bag"
    proc = start("bag_record", "--ros-args", "-p", f"output:={bag}", log_dir=tmp_path, env=ENV)
    try:
        wanted = [p for name, p in pubs.items() if name.startswith("/gyropto/")] + [diag]
        assert wait_until(lambda: all(p.get_subscription_count() for p in wanted), 20.0, node)
        for k in range(20):
            for p in pubs.values():
                p.publish(Float64(data=float(k)))
            diag.publish(DiagnosticArray())
            wait_until(lambda: False, 0.01, node)
        wait_until(lambda: False, 0.5, node)
        code, _ = interrupt(proc, timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert code == 0
    counts = {name: t.count for name, t in bags.bag_info(bag).topics.items()}
    assert counts.get("/gyropto/generator/power") == 20 and counts.get("/gyropto/some/new/topic") == 20
    assert counts.get("/diagnostics", 0) >= 20  # ours, plus the recorder's own counts
    assert "/elsewhere/power" not in counts


def test_with_use_sim_time_the_stamps_are_clock_time(bag_context, tmp_path):
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    from gyropto_ros.io import bags, contract

    node = Node("sim_time_publisher", context=bag_context)
    clock = node.create_publisher(Clock, contract.CLOCK, contract.CLOCK_QOS)
    power = node.create_publisher(Float64, contract.absolute(contract.GENERATOR_POWER), contract.MEASUREMENT_PUBLISH)
    bag = tmp_path / "bag"
    proc = start("bag_record", "--ros-args", "-p", f"output:={bag}", "-p", "use_sim_time:=true",
                 "-p", "topics:=[generator/power]", log_dir=tmp_path, env=ENV)
    sim_t = 1000  # s
    try:
        assert wait_until(lambda: power.get_subscription_count() > 0 and clock.get_subscription_count() > 0, 20.0, node)
        for k in range(10):
            msg = Clock()
            msg.clock.sec = sim_t + k
            # /clock reaches the recorder first; the first one is sent a few times, since the publisher may
            # see the time source's reader matched before that reader has matched it (VOLATILE: lost)
            for _ in range(5 if k == 0 else 1):
                clock.publish(msg)
                wait_until(lambda: False, 0.2, node)
            power.publish(Float64(data=float(k)))
            wait_until(lambda: False, 0.05, node)
        wait_until(lambda: False, 0.5, node)
        code, _ = interrupt(proc, timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert code == 0
    stamps = [s for _, _, s, _ in bags.read_messages(bag)]
    assert len(stamps) == 10
    # each message stamped with the /clock time sent just before it (not the wall clock, ~1.8e18 ns)
    assert [round(s * 1e-9) for s in stamps] == [sim_t + k for k in range(10)]


def test_best_effort_rig_driver_on_a_contract_topic_is_recorded(bag_context, tmp_path):
    """The contract topics are subscribed RELIABLE up front, which a best-effort publisher does not
    match: the recorder sees the weaker offer and subscribes again to match it."""
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosbags.interfaces import QosReliability
    from sensor_msgs.msg import JointState

    from gyropto_ros.io import bags, contract

    node = Node("rig_driver", context=bag_context)
    topic = contract.absolute(contract.JOINT_STATES)
    pub = node.create_publisher(JointState, topic, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    bag = tmp_path / "bag"
    proc = start("bag_record", "--ros-args", "-p", f"output:={bag}", "-p", "topics:=[joint_states]",
                 log_dir=tmp_path, env=ENV)
    try:
        assert wait_until(lambda: pub.get_subscription_count() > 0, 20.0, node), \
            (tmp_path / "bag_record.log").read_text()
        wait_until(lambda: False, 0.3, node)
        for k in range(100):
            pub.publish(JointState(name=list(contract.JOINT_NAMES), position=[float(k)] * 5))
            wait_until(lambda: False, 0.01, node)
        wait_until(lambda: False, 0.5, node)
        code, _ = interrupt(proc, timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert code == 0
    info = bags.bag_info(bag).topics[topic]
    assert info.count >= 98, info.count  # best effort on localhost at 100 Hz: next to nothing lost
    assert info.offered_qos[0].reliability == QosReliability.BEST_EFFORT
    assert "subscribing again" in (tmp_path / "bag_record.log").read_text()


def test_the_offers_are_stored_as_a_jazzy_recorder_stores_discovered_ones(recorded):
    """What discovery reports of an rclpy publisher: history and depth unknown, durations it did not set infinite
    (RMW_DURATION_INFINITE, not Foxy's 2147483647/4294967295), policies by name; in metadata.yaml and in the
    MCAP channel alike."""

    from gyropto_ros.io import contract

    bag = recorded[0]
    raw = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    by_topic = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in raw["topics_with_message_count"]}
    topic = contract.absolute(contract.JOINT_STATES)
    infinite = {"sec": 9223372036, "nsec": 854775807}
    expected = {"history": "unknown", "depth": 0, "reliability": "reliable", "durability": "volatile",
                "deadline": infinite, "lifespan": infinite, "liveliness": "automatic",
                "liveliness_lease_duration": infinite, "avoid_ros_namespace_conventions": False}
    assert by_topic[topic]["offered_qos_profiles"] == [expected]
    assert raw["relative_file_paths"] == ["bag_0.mcap"] and raw["ros_distro"]
    _, channel = mcap_channels(bag / "bag_0.mcap")[topic]
    assert yaml.safe_load(channel["offered_qos_profiles"]) == [expected]
    assert channel["topic_type_hash"] == by_topic[topic]["type_description_hash"]


def _call(node, srv_type, name, request, timeout=10.0):
    client = node.create_client(srv_type, name)
    try:
        assert wait_until(client.service_is_ready, timeout, spin=node), f"{name} is not served"
        future = client.call_async(request)
        assert wait_until(future.done, timeout, spin=node), f"{name} did not answer"
        return future.result()
    finally:
        node.destroy_client(client)


def test_in_a_namespace_it_records_that_namespace_and_serves_its_parameters(bag_context, tmp_path):
    """``-r __ns:=/rig7`` and no ``topics``: /rig7's topics are recorded, another device's are not; the
    parameters are served, described from the schema and read-only."""
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from gyropto_ros.io import bags, contract

    node = Node("two_devices", context=bag_context)
    ours = node.create_publisher(Float64, "/rig7/generator/power", contract.MEASUREMENT_PUBLISH)
    other = node.create_publisher(Float64, "/rig8/generator/power", contract.MEASUREMENT_PUBLISH)
    bag = tmp_path / "bag"
    proc = start("bag_record", "--ros-args", "-r", "__ns:=/rig7", "-p", f"output:={bag}", log_dir=tmp_path, env=ENV)
    log = tmp_path / "bag_record.log"
    try:
        assert wait_until(lambda: ours.get_subscription_count() > 0, 20.0, spin=node), log.read_text()
        got = _call(node, GetParameters, "/rig7/bag_record/get_parameters",
                    GetParameters.Request(names=["topics", "discovery_period"]))
        assert list(got.values[0].string_array_value) == ["*", "/diagnostics", "/clock"]
        assert got.values[1].double_value == 0.1
        described = _call(node, DescribeParameters, "/rig7/bag_record/describe_parameters",
                          DescribeParameters.Request(names=["discovery_period"])).descriptors[0]
        assert described.read_only and "[s]" in described.description
        assert described.floating_point_range[0].from_value == 0.0
        refused = _call(node, SetParameters, "/rig7/bag_record/set_parameters", SetParameters.Request(
            parameters=[Parameter(name="discovery_period", value=ParameterValue(type=3, double_value=0.5))]))
        assert not refused.results[0].successful
        for k in range(20):
            ours.publish(Float64(data=float(k)))
            other.publish(Float64(data=-1.0))
            wait_until(lambda: False, 0.01, spin=node)
        # an absence is judged over a window: 5 discovery periods in which the recorder would take the other
        # device's topic if its patterns matched it
        wait_until(lambda: False, 0.5, spin=node)
        code, _ = interrupt(proc, timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert code == 0, log.read_text()
    topics = bags.bag_info(bag).topics
    assert topics["/rig7/generator/power"].count == 20
    assert "/rig8/generator/power" not in topics
    assert all(t.startswith("/rig7/") or t in ("/diagnostics", "/clock") for t in topics), sorted(topics)
