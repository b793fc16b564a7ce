"""rosbag2 bags as a Jazzy recorder writes them (version 9, MCAP storage, offered QoS and type hashes in the
metadata and the MCAP channels: ``io/bag_format.py``), written on ``rosbags``' MCAP writer and read with ``rosbags``.

Generic over message types: messages stay serialized CDR end to end (the recorder subscribes raw, the
player publishes raw bytes); a type's definition comes from rosbags' Jazzy typestore, or from the
``.msg`` files of the installed interface packages. Stamps are integer nanoseconds.

Everything that can go wrong with a bag (exists already, truncated, corrupt, not a bag, missing topics)
raises ``BagError`` with a one-line message naming the bag. ``BagError`` is a ``ConfigError``, so a node
that meets one while starting refuses to start with that message (``node_support.run_node``).
"""

from __future__ import annotations

import fnmatch
import importlib
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Sequence

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from gyropto_ros.config import ConfigError
from gyropto_ros.io import bag_format, contract

BAG_VERSION = bag_format.VERSION
STORAGE = bag_format.STORAGE_IDENTIFIER
RECORD_DEPTH = 10000  # per topic: the recorder may fall behind for seconds on a shared machine and catch up


class BagError(ConfigError):
    """A bag cannot be written or read; the message names the bag and says why, on one line."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(a) for a in exc.args) if exc.args else type(exc).__name__
    return " ".join(text.split()) or type(exc).__name__


# ---------------------------------------------------------------------------------------------- QoS
_RELIABILITY = {ReliabilityPolicy.RELIABLE: QosReliability.RELIABLE,
                ReliabilityPolicy.BEST_EFFORT: QosReliability.BEST_EFFORT,
                ReliabilityPolicy.SYSTEM_DEFAULT: QosReliability.SYSTEM_DEFAULT}
_DURABILITY = {DurabilityPolicy.VOLATILE: QosDurability.VOLATILE,
               DurabilityPolicy.TRANSIENT_LOCAL: QosDurability.TRANSIENT_LOCAL,
               DurabilityPolicy.SYSTEM_DEFAULT: QosDurability.SYSTEM_DEFAULT}
_HISTORY = {HistoryPolicy.KEEP_LAST: QosHistory.KEEP_LAST, HistoryPolicy.KEEP_ALL: QosHistory.KEEP_ALL,
            HistoryPolicy.SYSTEM_DEFAULT: QosHistory.SYSTEM_DEFAULT}
_LIVELINESS = {LivelinessPolicy.AUTOMATIC: QosLiveliness.AUTOMATIC,
               LivelinessPolicy.MANUAL_BY_TOPIC: QosLiveliness.MANUAL_BY_TOPIC,
               LivelinessPolicy.SYSTEM_DEFAULT: QosLiveliness.SYSTEM_DEFAULT}


def _to_time(d: Duration) -> QosTime:
    """A QoS duration; rmw's infinite (INT64_MAX ns, what discovery reports for "not set") in Jazzy's form."""
    ns = d.nanoseconds
    t = bag_format.duration(bag_format.INT64_MAX if ns < 0 else ns)
    return QosTime(t["sec"], t["nsec"])


def _from_time(t: QosTime) -> Duration:
    if bag_format.is_infinite(t.sec, t.nsec):
        return Duration(nanoseconds=0)  # 0 = unspecified in rclpy: the middleware's default, infinite
    return Duration(seconds=t.sec, nanoseconds=t.nsec)


def _time_ns(t: QosTime) -> int:
    return bag_format.INT64_MAX if bag_format.is_infinite(t.sec, t.nsec) else t.sec * 1_000_000_000 + t.nsec


def qos_entry(qos: Qos) -> dict:
    """A rosbags ``Qos`` as rosbag2 (version 9) writes it in metadata.yaml and the MCAP channel."""
    return bag_format.qos_entry(qos.history.value, qos.depth, qos.reliability.value, qos.durability.value,
                                _time_ns(qos.deadline), _time_ns(qos.lifespan), qos.liveliness.value,
                                _time_ns(qos.liveliness_lease_duration), qos.avoid_ros_namespace_conventions)


def qos_to_bag(profile: QoSProfile) -> Qos:
    """An rclpy QoS profile as rosbags' ``Qos`` (what the metadata stores)."""
    return Qos(
        history=_HISTORY.get(profile.history, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=_RELIABILITY.get(profile.reliability, QosReliability.UNKNOWN),
        durability=_DURABILITY.get(profile.durability, QosDurability.UNKNOWN),
        deadline=_to_time(profile.deadline),
        lifespan=_to_time(profile.lifespan),
        liveliness=_LIVELINESS.get(profile.liveliness, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=_to_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def qos_from_bag(qos: Qos) -> QoSProfile:
    """The rclpy profile to publish a recorded topic with (unknown policies → system default)."""
    inverse = lambda table, value, default: next((k for k, v in table.items() if v == value), default)  # noqa: E731
    history = inverse(_HISTORY, qos.history, HistoryPolicy.KEEP_LAST)
    return QoSProfile(
        history=history,
        depth=max(1, int(qos.depth)),
        reliability=inverse(_RELIABILITY, qos.reliability, ReliabilityPolicy.RELIABLE),
        durability=inverse(_DURABILITY, qos.durability, DurabilityPolicy.VOLATILE),
        deadline=_from_time(qos.deadline),
        lifespan=_from_time(qos.lifespan),
        liveliness=inverse(_LIVELINESS, qos.liveliness, LivelinessPolicy.AUTOMATIC),
        liveliness_lease_duration=_from_time(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
    )


def recording_qos(offered: Sequence[QoSProfile], depth: int = RECORD_DEPTH) -> QoSProfile:
    """The subscription that matches every offer and loses nothing it can avoid losing: RELIABLE when
    every publisher is reliable (a reliable request does not match a best-effort offer), TRANSIENT_LOCAL
    when every publisher keeps history for late joiners, and a deep KEEP_LAST queue."""
    reliable = bool(offered) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(depth, *(int(q.depth) for q in offered)) if offered else depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def matches(subscription: QoSProfile, offered: Sequence[QoSProfile]) -> bool:
    """True when a subscription's reliability and durability requests are met by every offer."""
    reliable = subscription.reliability == ReliabilityPolicy.RELIABLE
    latched = subscription.durability == DurabilityPolicy.TRANSIENT_LOCAL
    return all((not reliable or q.reliability == ReliabilityPolicy.RELIABLE)
               and (not latched or q.durability == DurabilityPolicy.TRANSIENT_LOCAL) for q in offered)


def playback_qos(offered: Sequence[Qos], depth: int = RECORD_DEPTH) -> QoSProfile:
    """The publisher for a recorded topic: the first recorded offer (as ``ros2 bag play`` does), with a
    queue at least ``depth`` deep so a fast replay does not overwrite what a reliable reader has not
    yet acknowledged; RELIABLE, VOLATILE when the bag holds no QoS."""
    if not offered:
        return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
    profile = qos_from_bag(offered[0])
    profile.depth = max(profile.depth, depth)
    return profile


# ------------------------------------------------------------------------------------- topic choice
def select_topics(names: Iterable[str], patterns: Sequence[str], namespace: str = contract.NAMESPACE) -> list[str]:
    """The names matching any pattern (fnmatch; ``*`` crosses ``/``; a relative pattern resolves in
    ``namespace``, as a relative topic name does: ``*`` is every topic of the namespace, ``/*`` every
    topic), in their given order."""
    full = [contract.absolute(p, namespace) for p in patterns if p]
    return [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in full)]


def parse_remaps(rules: Sequence[str], namespace: str = contract.NAMESPACE) -> dict[str, str]:
    """``["from:=to", ...]`` → {absolute from: absolute to} (relative names resolve in ``namespace``); empty
    entries are ignored."""
    out = {}
    for rule in rules:
        if not rule.strip():
            continue
        src, sep, dst = rule.partition(":=")
        if not sep or not src.strip() or not dst.strip():
            raise ConfigError(f"remap rule '{rule}': must read 'from:=to' (e.g. joint_states:=/rig/joint_states)")
        out[contract.absolute(src.strip(), namespace)] = contract.absolute(dst.strip(), namespace)
    return out


def message_class(msgtype: str):
    """``"sensor_msgs/msg/JointState"`` → the rclpy message class (the type support of raw pub/sub)."""
    pkg, _, name = msgtype.rpartition("/")
    try:
        return getattr(importlib.import_module(pkg.replace("/", ".")), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise BagError(f"message type {msgtype}: not importable here ({_one_line(exc)})") from None


# ------------------------------------------------------------------------------------ type definitions
_typestore = None
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string", "wstring", "time", "duration"}


def typestore():
    """rosbags' Jazzy typestore, extended on demand with the installed ``.msg`` files."""
    global _typestore
    if _typestore is None:
        from rosbags.typesys import Stores, get_typestore

        _typestore = get_typestore(Stores.ROS2_JAZZY)
    return _typestore


def _register_from_share(msgtype: str, seen: set[str] | None = None) -> None:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    from rosbags.typesys import get_types_from_msg

    store = typestore()
    seen = set() if seen is None else seen
    if msgtype in store.fielddefs or msgtype in seen:
        return
    seen.add(msgtype)
    pkg, _, name = msgtype.partition("/msg/")
    try:
        text = (Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg").read_text()
    except (PackageNotFoundError, OSError) as exc:
        raise BagError(f"message type {msgtype}: no definition found ({_one_line(exc)})") from None
    for line in text.splitlines():
        words = line.split("#", 1)[0].split()
        if not words or "=" in words[0] or (len(words) > 1 and words[1].startswith("=")):
            continue
        base = re.sub(r"<=\d+|\[.*\]", "", words[0])
        if base in _PRIMITIVES:
            continue
        dep = base if "/" in base else f"{pkg}/{base}"
        if base == "Header":
            dep = "std_msgs/Header"
        dep = dep.replace("/", "/msg/", 1) if "/msg/" not in dep else dep
        _register_from_share(dep, seen)
    store.register(get_types_from_msg(text, msgtype))


def type_definition(msgtype: str) -> tuple[str, str]:
    """(message definition text, RIHS01 hash) of a type, as the bag's metadata wants them."""
    store = typestore()
    if msgtype not in store.fielddefs:
        _register_from_share(msgtype)
    try:
        msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
        return msgdef, store.hash_rihs01(msgtype)
    except Exception as exc:  # TypesysError and friends
        raise BagError(f"message type {msgtype}: cannot describe it ({_one_line(exc)})") from None


# ------------------------------------------------------------------------------------------- writing
def _rosbag2_writer_class():
    """rosbags' bag writer with the storage file, channel metadata and metadata.yaml of a Jazzy recorder
    (``bag_format``); rosbags' own writes ``<bag>.mcap``, only ``offered_qos_profiles`` in a channel, its keys
    sorted and ``ros_distro: rosbags``."""
    from io import BytesIO

    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string

    class Rosbag2McapStorage(McapWriter):
        def __init__(self, path: Path, compression) -> None:
            super().__init__(path, compression)  # writes the MCAP magic and header to <bag>/<bag>.mcap
            self.bio.close()
            self.path = self.path.rename(path / bag_format.storage_file_name(path))
            self.bio = self.path.open("r+b")
            self.bio.seek(0, 2)

        def add_connection(self, connection, offered_qos_profiles: str) -> None:
            qos = [qos_entry(q) for q in connection.ext.offered_qos_profiles]
            metadata = BytesIO()
            for key, value in ((bag_format.CHANNEL_QOS_KEY, bag_format.dump(qos) if qos else ""),
                               (bag_format.CHANNEL_HASH_KEY, connection.digest)):
                write_string(metadata, key)
                write_string(metadata, value)
            self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                         connection.ext.serialization_format, metadata.getvalue()))
            self.channel_stats[connection.id] = 0
            write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    class Rosbag2Writer(Writer):
        STORAGE_PLUGINS = {StoragePlugin.MCAP: Rosbag2McapStorage}

        def __init__(self, path: Path, custom_data: dict[str, str] | None = None):
            super().__init__(path, version=bag_format.VERSION, storage_plugin=StoragePlugin.MCAP)
            self.custom_data = dict(custom_data or {})

        def close(self) -> None:
            storage, self.storage = self.storage, None
            count = sum(self.counts.values())
            topics = [bag_format.topic_information(c.topic, c.msgtype,
                                                   [qos_entry(q) for q in c.ext.offered_qos_profiles],
                                                   c.digest, self.counts[c.id]) for c in self.connections]
            info = bag_format.metadata(storage.path.name, self.min_timestamp,
                                       max(0, self.max_timestamp - self.min_timestamp), count, topics,
                                       self.custom_data)
            storage.close(self.version, bag_format.dump(info))
            tmp = self.metapath.with_suffix(".yaml.tmp")
            tmp.write_text(bag_format.metadata_file_text(info), "utf8")
            tmp.replace(self.metapath)

    return Rosbag2Writer


class BagWriter:
    """A rosbag2 bag being written: ``add_topic`` once per topic, then ``write`` serialized messages;
    ``close`` writes the index and metadata.yaml (a bag without it is unreadable: always close)."""

    def __init__(self, path: str | Path, custom_data: dict[str, str] | None = None):
        from rosbags.rosbag2 import WriterError

        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"bag {self.path}: exists already; not overwriting it (choose another output)")
        try:
            self._writer = _rosbag2_writer_class()(self.path, custom_data)
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f"bag {self.path}: cannot create it ({_one_line(exc)})") from None
        self._connections = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, name: str, msgtype: str, offered: Sequence[QoSProfile | Qos] = (),
                  type_hash: str | None = None) -> None:
        msgdef, rihs01 = type_definition(msgtype)
        if type_hash and type_hash.startswith("RIHS01_") and type_hash != rihs01:
            rihs01 = type_hash  # the publisher's word wins: it is what a reader will check against
        qos = [q if isinstance(q, Qos) else qos_to_bag(q) for q in offered]
        self._connections[name] = self._writer.add_connection(
            name, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=qos)
        self.counts[name] = 0

    def has_topic(self, name: str) -> bool:
        return name in self._connections

    def write(self, name: str, stamp: int, data: bytes) -> None:
        self._writer.write(self._connections[name], int(stamp), data)
        self.counts[name] += 1

    def close(self) -> None:
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()


# ------------------------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    count: int
    offered_qos: tuple[Qos, ...] = ()


@dataclass(frozen=True)
class BagInfo:
    path: Path
    version: int
    storage: str
    start: int  # ns
    duration: int  # ns
    topics: dict[str, TopicInfo] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())


def _metadata(path: Path) -> dict:
    import yaml

    meta_path = path / "metadata.yaml"
    if not path.is_dir():
        raise BagError(f"bag {path}: not a bag folder (no such directory)")
    if not meta_path.is_file():
        raise BagError(f"bag {path}: no metadata.yaml (recording not closed cleanly, or not a rosbag2 bag)")
    try:
        meta = yaml.safe_load(meta_path.read_text())["rosbag2_bagfile_information"]
    except Exception as exc:
        raise BagError(f"bag {path}: metadata.yaml is unreadable ({_one_line(exc)})") from None
    return meta


def bag_info(path: str | Path) -> BagInfo:
    """What the bag holds, from its metadata and storage summary (opens the storage: a truncated or
    corrupt MCAP file fails here)."""
    path = Path(path)
    meta = _metadata(path)
    with open_reader(path) as reader:
        topics = {}
        for conn in reader.connections:
            qos = tuple(getattr(conn.ext, "offered_qos_profiles", ()) or ())
            prev = topics.get(conn.topic)
            count = conn.msgcount + (prev.count if prev else 0)
            topics[conn.topic] = TopicInfo(conn.topic, conn.msgtype, count, qos or (prev.offered_qos if prev else ()))
        return BagInfo(path, int(meta.get("version", 0)), str(meta.get("storage_identifier", "")),
                       reader.start_time if reader.message_count else 0,
                       reader.duration if reader.message_count else 0, topics)


class open_reader:
    """``with open_reader(path) as reader``: rosbags' AnyReader on a rosbag2 folder, with its errors as
    one-line ``BagError``s."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __enter__(self):
        from rosbags.highlevel import AnyReader

        _metadata(self.path)
        try:
            self.reader = AnyReader([self.path], default_typestore=typestore())
            self.reader.open()
        except Exception as exc:  # ReaderError, AnyReaderError, OSError, YAML errors
            raise BagError(f"bag {self.path}: unreadable, truncated or corrupt ({_one_line(exc)})") from None
        return self.reader

    def __exit__(self, *exc_info):
        try:
            self.reader.close()
        except Exception:
            pass
        return False


def read_messages(path: str | Path, topics: Sequence[str] | None = None, start_offset: float = 0.0
                  ) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, msgtype, stamp ns, serialized CDR) in stamp order, from ``start_offset`` s after the
    bag's start; ``topics`` (absolute names) limits the choice. Corruption met midway → BagError."""
    path = Path(path)
    with open_reader(path) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        start = reader.start_time + int(round(start_offset * 1e9)) if start_offset > 0 else None
        it = reader.messages(connections=conns, start=start) if conns else iter(())
        while True:
            try:
                conn, stamp, data = next(it)
            except StopIteration:
                return
            except Exception as exc:
                raise BagError(f"bag {path}: corrupt or truncated data ({_one_line(exc)})") from None
            yield conn.topic, conn.msgtype, stamp, bytes(data)


def read_topics(path: str | Path, topics: Sequence[str]) -> dict[str, list[tuple[int, object]]]:
    """Deserialized messages (rclpy classes) of the given (absolute) topics: {topic: [(stamp ns,
    message), ...]}; topics the bag lacks are absent. Deserialized with rclpy's own CDR, the one that
    wrote them (rosbags' deserializer rejects Fast-CDR's end padding after an empty float64 array)."""
    from rclpy.serialization import deserialize_message

    path = Path(path)
    out: dict[str, list[tuple[int, object]]] = {}
    classes: dict[str, type] = {}
    for topic, msgtype, stamp, data in read_messages(path, topics):
        if msgtype not in classes:
            classes[msgtype] = message_class(msgtype)
        try:
            msg = deserialize_message(data, classes[msgtype])
        except Exception as exc:
            raise BagError(f"bag {path}: a {msgtype} message on {topic} does not deserialize "
                           f"({_one_line(exc)})") from None
        out.setdefault(topic, []).append((stamp, msg))
    return out


# ---------------------------------------------------------------------------------------- playback
def playback_offsets(stamps: Sequence[int], rate: float = 1.0) -> list[float]:
    """Wall-clock offsets [s] from the first message at which to publish each stamp [ns], time scaled
    by ``rate`` (2.0 = twice as fast)."""
    if not rate > 0:
        raise ConfigError(f"rate = {rate}: must be > 0")
    if not stamps:
        return []
    t0 = stamps[0]
    return [(s - t0) * 1e-9 / rate for s in stamps]
