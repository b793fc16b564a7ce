"""The rosbag2 bag format of ROS 2 Jazzy (metadata version 9, MCAP storage), as facts and as text (pure).

A Jazzy recorder (rosbag2_cpp's SequentialWriter with rosbag2_storage_mcap) writes a bag folder ``<bag>/`` with

- ``<bag>_0.mcap``: the storage file, named ``<folder name>_<index>`` plus the plugin's ``.mcap``
  (SequentialWriter::format_storage_uri, mcap_storage.cpp's FILE_EXTENSION). Each MCAP channel's metadata
  holds ``offered_qos_profiles`` (the YAML text of the offers, policies by name) and ``topic_type_hash``
  (the type's RIHS01 hash) (MCAPStorage::create_topic); the schema is the ``ros2msg`` definition. A
  metadata record named ``rosbag2`` holds ``serialized_metadata``: the same YAML as metadata.yaml without
  its outer key (MCAPStorage::update_metadata).
- ``metadata.yaml``: ``rosbag2_bagfile_information`` with the keys in ``METADATA_KEYS`` order
  (convert<BagMetadata>::encode in rosbag2_storage/yaml.hpp), written by yaml-cpp's emitter (block style,
  a sequence under a key indented by two, an empty string as ``""``, an empty map as ``~``).
- ``ros_distro``: the ROS_DISTRO environment variable of the recorder.
- QoS (rosbag2_storage/qos.cpp, version 9): history, reliability, durability and liveliness by the names of
  rmw's ``rmw_qos_*_policy_to_str`` (``unknown`` for UNKNOWN), keys in ``QOS_KEYS`` order; durations as
  ``{sec, nsec}``; an infinite duration is RMW_DURATION_INFINITE, ``sec: 9223372036, nsec: 854775807``.
  A reader also takes the older "infinite" forms (``FOXY_INFINITE``) as infinite.

``gyropto_ros.io.bags`` writes bags with these facts (on rosbags' MCAP writer) and reads them with rosbags.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

VERSION = 9
STORAGE_IDENTIFIER = "mcap"
STORAGE_EXTENSION = ".mcap"
SERIALIZATION_FORMAT = "cdr"
SCHEMA_ENCODING = "ros2msg"
METADATA_FILE = "metadata.yaml"
METADATA_ROOT = "rosbag2_bagfile_information"
MCAP_PROFILE = "ros2"
MCAP_METADATA_NAME = "rosbag2"  # the MCAP metadata record ...
MCAP_METADATA_KEY = "serialized_metadata"  # ... and its key
CHANNEL_QOS_KEY = "offered_qos_profiles"  # MCAP channel metadata keys
CHANNEL_HASH_KEY = "topic_type_hash"
DEFAULT_DISTRO = "jazzy"  # where ROS_DISTRO is not set (the PyPI-wheel install)

METADATA_KEYS = ("version", "storage_identifier", "duration", "starting_time", "message_count",
                 "topics_with_message_count", "compression_format", "compression_mode", "relative_file_paths",
                 "files", "custom_data", "ros_distro")
TOPIC_METADATA_KEYS = ("name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash")
TOPIC_INFORMATION_KEYS = ("topic_metadata", "message_count")
FILE_KEYS = ("path", "starting_time", "duration", "message_count")
QOS_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions")

# rmw's names of the policy values (rmw_qos_*_policy_to_str); any other value is written "unknown"
HISTORY_NAMES = {0: "system_default", 1: "keep_last", 2: "keep_all"}
RELIABILITY_NAMES = {0: "system_default", 1: "reliable", 2: "best_effort", 4: "best_available"}
DURABILITY_NAMES = {0: "system_default", 1: "transient_local", 2: "volatile", 4: "best_available"}
LIVELINESS_NAMES = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 5: "best_available"}
UNKNOWN = "unknown"

INT64_MAX = 2**63 - 1
INFINITE = (9223372036, 854775807)  # RMW_DURATION_INFINITE = INT64_MAX ns as {sec, nsec}
FOXY_INFINITE = ((0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF))  # Fast DDS's and Connext's older forms


def ros_distro(environ: Mapping[str, str] | None = None) -> str:
    """The bag's ``ros_distro``: ROS_DISTRO, else ``jazzy``."""
    return (os.environ if environ is None else environ).get("ROS_DISTRO") or DEFAULT_DISTRO


def storage_file_name(bag: str | Path, index: int = 0) -> str:
    """The storage file of a bag folder: ``<folder name>_<index>.mcap``."""
    return f"{Path(bag).name}_{index}{STORAGE_EXTENSION}"


def duration(ns: int) -> dict:
    """A QoS duration [ns] as rosbag2 writes it; INT64_MAX ns (rmw's infinite) or more as RMW_DURATION_INFINITE."""
    ns = int(ns)
    if ns >= INT64_MAX:
        return {"sec": INFINITE[0], "nsec": INFINITE[1]}
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def is_infinite(sec: int, nsec: int) -> bool:
    """True for every form of "infinite" a bag may hold (Jazzy's and the older ones)."""
    return (sec, nsec) == INFINITE or (sec, nsec) in FOXY_INFINITE or sec * 1_000_000_000 + nsec >= INT64_MAX


def qos_entry(history: int, depth: int, reliability: int, durability: int, deadline_ns: int, lifespan_ns: int,
              liveliness: int, liveliness_lease_ns: int, avoid_ros_namespace_conventions: bool) -> dict:
    """One offered QoS profile as rosbag2 (version 9) writes it; policies are rmw's enum values."""
    return {
        "history": HISTORY_NAMES.get(int(history), UNKNOWN),
        "depth": int(depth),
        "reliability": RELIABILITY_NAMES.get(int(reliability), UNKNOWN),
        "durability": DURABILITY_NAMES.get(int(durability), UNKNOWN),
        "deadline": duration(deadline_ns),
        "lifespan": duration(lifespan_ns),
        "liveliness": LIVELINESS_NAMES.get(int(liveliness), UNKNOWN),
        "liveliness_lease_duration": duration(liveliness_lease_ns),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def topic_information(name: str, msgtype: str, offered: Sequence[dict], type_hash: str, count: int) -> dict:
    return {
        "topic_metadata": {"name": name, "type": msgtype, "serialization_format": SERIALIZATION_FORMAT,
                           "offered_qos_profiles": list(offered), "type_description_hash": type_hash},
        "message_count": int(count),
    }


def metadata(storage_file: str, start_ns: int, duration_ns: int, message_count: int, topics: Sequence[dict],
             custom_data: Mapping[str, str] | None = None, distro: str | None = None) -> dict:
    """``rosbag2_bagfile_information`` of a one-file, uncompressed bag, keys in rosbag2's order."""
    return {
        "version": VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": int(message_count),
        "topics_with_message_count": list(topics),
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [storage_file],
        "files": [{"path": storage_file, "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
                   "duration": {"nanoseconds": int(duration_ns)}, "message_count": int(message_count)}],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ros_distro() if distro is None else distro,
    }


def metadata_file_text(info: dict) -> str:
    """metadata.yaml: ``info`` under ``rosbag2_bagfile_information`` (yaml-cpp's stream output: no newline at
    the end)."""
    return dump({METADATA_ROOT: info})


# ------------------------------------------------------------------------------ yaml-cpp's block style
def dump(value: Any) -> str:
    """``value`` (dicts in their order, lists, str, int, bool, None) as yaml-cpp's ``YAML::Dump`` writes it
    (no newline at the end)."""
    return "\n".join(_lines(value, 0))


def _scalar(value: Any) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    text = str(value)
    if text and "\n" not in text and text == text.strip() and _plain_reads_back(text):
        return text
    return json.dumps(text)  # a double-quoted YAML scalar ("" for the empty string)


def _plain_reads_back(text: str) -> bool:
    try:
        return yaml.safe_load(text) == text
    except yaml.YAMLError:
        return False


def _lines(value: Any, indent: int) -> list[str]:
    pad = " " * indent
    if isinstance(value, dict):
        if not value:
            return [pad + "~"]
        out = []
        for key, item in value.items():
            head = f"{pad}{_scalar(key)}:"
            if isinstance(item, dict) and item:
                out += [head, *_lines(item, indent + 2)]
            elif isinstance(item, list) and item:
                out += [head, *_lines(item, indent + 2)]
            else:
                out.append(f"{head} {_inline_empty(item)}")
        return out
    if isinstance(value, list):
        if not value:
            return [pad + "[]"]
        out = []
        for item in value:
            if isinstance(item, (dict, list)) and item:
                inner = _lines(item, indent + 2)
                out += [f"{pad}- {inner[0].lstrip()}", *inner[1:]]
            else:
                out.append(f"{pad}- {_inline_empty(item)}")
        return out
    return [pad + _scalar(value)]


def _inline_empty(value: Any) -> str:
    if isinstance(value, dict):
        return "~"  # yaml-cpp writes an empty map node (nothing assigned) as null
    if isinstance(value, list):
        return "[]"
    return _scalar(value)
