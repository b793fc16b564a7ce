"""The arguments of ``launch/gyropto.launch.py`` and what they make of the nodes (pure: no launch, no rclpy).

The launch file declares ``ARGUMENTS`` (so ``ros2 launch gyropto_ros gyropto.launch.py --show-args`` documents
each) and hands their values to ``plan``, which refuses a bad value with a message naming it and returns what
each node gets: its parameters (after the package's config/ file and the optional ``params_file``), remaps
and ROS arguments. Tested without launch (test/test_launch_file.py); the same plan starts the nodes on a full
ROS install.
"""

from __future__ import annotations

from dataclasses import dataclass

from gyropto_ros.parameters import PARAMETER_FILES  # noqa: F401 - each node's config/ file, for the launch file
from gyropto_ros.waves import sea_state_names

LOG_LEVELS = ("debug", "info", "warn", "error", "fatal")


@dataclass(frozen=True)
class Argument:
    name: str
    default: str
    description: str
    choices: tuple[str, ...] = ()


ARGUMENTS = (
    Argument("mode", "lockstep", "lockstep: the simulator waits for each command (faster than real time, "
             "repeatable; the controller on sim time); real_time: paced by the wall clock at control_rate "
             "(200 Hz), the controller on the wall clock as on a rig", ("lockstep", "real_time")),
    Argument("preset", "jonswap_design", "the sea state: a name of config/sea_states.yaml"),
    Argument("seed", "-1", "seed of a spectral sea state; -1 = the preset's own"),
    Argument("dof", "4", "3 (rigid spin axis) or 4 (magnetic coupling)", ("3", "4")),
    Argument("duration", "0", "seconds of sim time; 0 = until stopped"),
    Argument("namespace", "gyropto", "namespace of every node: one device per namespace"),
    Argument("clock_topic", "/clock", "the simulator's clock; 'clock' puts it in the namespace, for two devices on "
             "one domain"),
    Argument("record", "", "bag folder to record the namespace (and /diagnostics) to; empty = no recording"),
    Argument("log_level", "info", "log level of every node", LOG_LEVELS),
    Argument("params_file", "", "a YAML of ros__parameters applied after the package's config/ files"),
)


@dataclass(frozen=True)
class NodePlan:
    executable: str
    parameters: dict  # on top of the node's config/ file and params_file
    remaps: dict


class LaunchArgumentError(ValueError):
    """A launch argument's value is not allowed; the message names it and what would be right."""


def _number(values: dict, name: str, kind, low=None) -> float | int:
    text = values[name]
    try:
        value = kind(text)
    except ValueError:
        raise LaunchArgumentError(f"{name}:={text!r}: must be {'an integer' if kind is int else 'a number'}") from None
    if low is not None and value < low:
        raise LaunchArgumentError(f"{name}:={text}: must be >= {low}")
    return value


def plan(values: dict) -> list[NodePlan]:
    """What each node gets for these argument values (strings, as launch hands them over)."""
    values = {a.name: a.default for a in ARGUMENTS} | dict(values)
    for a in ARGUMENTS:
        if a.choices and values[a.name] not in a.choices:
            raise LaunchArgumentError(f"{a.name}:={values[a.name]!r}: must be one of {', '.join(a.choices)}")
    if values["preset"] not in sea_state_names():
        raise LaunchArgumentError(f"preset:={values['preset']!r}: must be one of {', '.join(sea_state_names())} "
                                  "(config/sea_states.yaml)")
    seed = _number(values, "seed", int, low=-1)
    duration = _number(values, "duration", float, low=0.0)
    namespace = values["namespace"].strip("/")
    if not namespace or not all(part.replace("_", "").isalnum() for part in namespace.split("/")):
        raise LaunchArgumentError(f"namespace:={values['namespace']!r}: must be a ROS namespace (letters, digits, "
                                  "underscores, parts separated by /)")
    lockstep = values["mode"] == "lockstep"
    remaps = {}
    if values["clock_topic"] != "/clock":
        remaps["/clock"] = values["clock_topic"]
    nodes = [
        NodePlan("wave_node", {"clock": "sim", "preset": values["preset"], "seed": seed}, remaps),
        NodePlan("sim_node", {"mode": values["mode"], "dof": int(values["dof"]), "duration": duration}, remaps),
        NodePlan("controller_node", {"use_sim_time": lockstep}, remaps),
    ]
    if values["record"]:
        nodes.insert(0, NodePlan("bag_record", {"output": values["record"], "use_sim_time": False}, remaps))
    return nodes
