"""The bags we write are what a Jazzy rosbag2 recorder writes (metadata.yaml, MCAP channels), and read back.

The expected texts below are rosbag2's format: the keys of convert<BagMetadata>::encode (rosbag2_storage/yaml.hpp)
in that order, yaml-cpp's block style, QoS policies by name (qos.cpp, version 9), RMW_DURATION_INFINITE as
``sec: 9223372036, nsec: 854775807``, and a channel's ``offered_qos_profiles`` and ``topic_type_hash``
(rosbag2_storage_mcap's MCAPStorage::create_topic).
"""

import json
import textwrap
from pathlib import Path

import pytest
import yaml
from bag_helpers import mcap_channels, mcap_metadata

METADATA_KEYS = ["version", "storage_identifier", "duration", "starting_time", "message_count",
                 "topics_with_message_count", "compression_format", "compression_mode", "relative_file_paths",
                 "files", "custom_data", "ros_distro"]
QOS_KEYS = ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
INFINITE = {"sec": 9223372036, "nsec": 854775807}
POWER_HASH = "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a"  # std_msgs/msg/Float64

# what a Jazzy recorder writes for an rclpy publisher it discovered (history and depth are not announced by DDS;
# the durations it did not set come back from discovery as infinite), as the MCAP channel's metadata value
DISCOVERED_OFFER = """\
- history: unknown
  depth: 0
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""

EXPECTED_METADATA = f"""\
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 2000000
  starting_time:
    nanoseconds_since_epoch: 1000000000
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: /rig1/generator/power
        type: std_msgs/msg/Float64
        serialization_format: cdr
        offered_qos_profiles:
{textwrap.indent(DISCOVERED_OFFER, ' ' * 10)}
        type_description_hash: {POWER_HASH}
      message_count: 3
    - topic_metadata:
        name: /rig1/wave/description
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 1
            reliability: reliable
            durability: transient_local
            deadline:
              sec: 0
              nsec: 0
            lifespan:
              sec: 0
              nsec: 0
            liveliness: system_default
            liveliness_lease_duration:
              sec: 0
              nsec: 0
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
      message_count: 0
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - bag_0.mcap
  files:
    - path: bag_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1000000000
      duration:
        nanoseconds: 2000000
      message_count: 3
  custom_data: ~
  ros_distro: DISTRO"""


def discovered_offer():
    """An offer as rclpy's graph reports a default publisher's: history UNKNOWN, depth 0, durations infinite."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    infinite = Duration(nanoseconds=2**63 - 1)
    return QoSProfile(history=HistoryPolicy.UNKNOWN, depth=0, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, deadline=infinite, lifespan=infinite,
                      liveliness=LivelinessPolicy.AUTOMATIC, liveliness_lease_duration=infinite)


def write_bag(path: Path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from gyropto_ros.io import bags, contract

    writer = bags.BagWriter(path)
    writer.add_topic("/rig1/generator/power", "std_msgs/msg/Float64", [discovered_offer()])
    writer.add_topic("/rig1/wave/description", "std_msgs/msg/String", [contract.LATCHED])
    for k in range(3):
        writer.write("/rig1/generator/power", 1_000_000_000 + k * 1_000_000, serialize_message(Float64(data=0.5 * k)))
    writer.close()
    return path


@pytest.fixture
def bag(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_DISTRO", raising=False)
    return write_bag(tmp_path / "bag")


# ---- metadata.yaml ---------------------------------------------------------------------------------------------
def test_the_bag_folder_holds_metadata_and_the_first_storage_file(bag):
    assert sorted(p.name for p in bag.iterdir()) == ["bag_0.mcap", "metadata.yaml"]


def test_metadata_yaml_is_what_a_jazzy_recorder_writes(bag):
    assert (bag / "metadata.yaml").read_text() == EXPECTED_METADATA.replace("DISTRO", "jazzy")


def test_metadata_fields_their_order_and_types(bag):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert list(meta) == METADATA_KEYS
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["duration"] == {"nanoseconds": 2_000_000}
    assert meta["starting_time"] == {"nanoseconds_since_epoch": 1_000_000_000}
    assert meta["relative_file_paths"] == ["bag_0.mcap"] and meta["files"][0]["path"] == "bag_0.mcap"
    assert list(meta["files"][0]) == ["path", "starting_time", "duration", "message_count"]
    topic = meta["topics_with_message_count"][0]
    assert list(topic) == ["topic_metadata", "message_count"]
    assert list(topic["topic_metadata"]) == ["name", "type", "serialization_format", "offered_qos_profiles",
                                             "type_description_hash"]
    qos = topic["topic_metadata"]["offered_qos_profiles"]
    assert isinstance(qos, list) and list(qos[0]) == QOS_KEYS  # version 9: a sequence, not a YAML string
    assert qos[0]["history"] == "unknown" and qos[0]["reliability"] == "reliable"
    assert qos[0]["deadline"] == qos[0]["lifespan"] == qos[0]["liveliness_lease_duration"] == INFINITE
    assert meta["custom_data"] is None and meta["ros_distro"] == "jazzy"


def test_ros_distro_comes_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_DISTRO", "rolling")
    bag = write_bag(tmp_path / "bag")
    assert (bag / "metadata.yaml").read_text() == EXPECTED_METADATA.replace("DISTRO", "rolling")


# ---- MCAP ------------------------------------------------------------------------------------------------------
def test_mcap_channels_carry_the_offered_qos_and_the_type_hash(bag):
    channels = mcap_channels(bag / "bag_0.mcap")
    encoding, power = channels["/rig1/generator/power"]
    assert encoding == "cdr"
    assert power == {"offered_qos_profiles": DISCOVERED_OFFER, "topic_type_hash": POWER_HASH}
    _, description = channels["/rig1/wave/description"]
    assert yaml.safe_load(description["offered_qos_profiles"])[0]["durability"] == "transient_local"
    assert description["topic_type_hash"].startswith("RIHS01_")


def test_mcap_holds_the_bag_metadata_as_rosbag2_reads_it(bag):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    record = mcap_metadata(bag / "bag_0.mcap")["rosbag2"]
    assert yaml.safe_load(record["serialized_metadata"]) == meta


def test_type_hashes_are_rosidls(tmp_path):
    """The RIHS01 hash of each contract type equals the one rosidl generated for the installed package."""
    from ament_index_python.packages import get_package_share_directory

    from gyropto_ros.contract import TOPICS
    from gyropto_ros.io import bags

    for msgtype in sorted({t.type for t in TOPICS.values()}):
        pkg, _, name = msgtype.split("/")
        described = json.loads((Path(get_package_share_directory(pkg)) / "msg" / f"{name}.json").read_text())
        rosidl = next(h["hash_string"] for h in described["type_hashes"] if h["type_name"] == msgtype)
        assert bags.type_definition(msgtype)[1] == rosidl, msgtype


# ---- reading it back ------------------------------------------------------------------------------------------
def test_our_reader_reads_it_back(bag):
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from rosbags.interfaces import QosTime

    from gyropto_ros.io import bags

    info = bags.bag_info(bag)
    assert (info.version, info.storage, info.message_count) == (9, "mcap", 3)
    assert info.start == 1_000_000_000
    power = info.topics["/rig1/generator/power"]
    assert power.offered_qos[0].deadline == QosTime(9223372036, 854775807)
    played = bags.playback_qos(power.offered_qos)
    assert played.reliability == ReliabilityPolicy.RELIABLE and played.deadline == Duration(nanoseconds=0)
    latched = bags.playback_qos(info.topics["/rig1/wave/description"].offered_qos)
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
    values = [m.data for _, m in bags.read_topics(bag, ["/rig1/generator/power"])["/rig1/generator/power"]]
    assert values == [0.0, 0.5, 1.0]


def test_every_infinite_form_reads_as_infinite():
    from rosbags.interfaces import QosTime

    from gyropto_ros.io import bag_format, bags

    for sec, nsec in [(9223372036, 854775807), (0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)]:
        assert bag_format.is_infinite(sec, nsec)
        assert bags._from_time(QosTime(sec, nsec)).nanoseconds == 0  # rclpy's unspecified: infinite
    assert not bag_format.is_infinite(10, 0)
    assert bags._from_time(QosTime(10, 5)).nanoseconds == 10_000_000_005


def test_yaml_cpp_style_of_strings_and_empties():
    from gyropto_ros.io import bag_format

    text = bag_format.dump({"a": "", "b": {}, "c": [], "d": "x: y", "e": "plain", "f": [{"g": 1, "h": True}]})
    assert text == 'a: ""\nb: ~\nc: []\nd: "x: y"\ne: plain\nf:\n  - g: 1\n    h: true'
    assert yaml.safe_load(text) == {"a": "", "b": None, "c": [], "d": "x: y", "e": "plain",
                                    "f": [{"g": 1, "h": True}]}
