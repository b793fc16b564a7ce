"""launch/gyropto.launch.py. launch is not installable on the PyPI-wheel setup: when it is importable the launch
description itself is checked; always, the argument table (gyropto_ros/launch_args.py, what the launch file
declares) and the plan it makes of the nodes."""

import ast
import importlib.util
from pathlib import Path

import pytest

from gyropto_ros.launch_args import ARGUMENTS, PARAMETER_FILES, LaunchArgumentError, plan
from gyropto_ros.waves import sea_state_names

ROOT = Path(__file__).resolve().parent.parent
LAUNCH = ROOT / "launch" / "gyropto.launch.py"
EXECUTABLES = {"wave_node", "sim_node", "controller_node", "bag_record"}


def by_node(values):
    return {n.executable: n for n in plan(values)}


def test_every_argument_the_issue_names_is_declared_with_a_description():
    names = [a.name for a in ARGUMENTS]
    assert names == ["mode", "preset", "seed", "dof", "duration", "namespace", "clock_topic", "record",
                     "log_level", "params_file"]
    assert all(len(a.description) > 20 for a in ARGUMENTS)
    source = LAUNCH.read_text()
    assert "DeclareLaunchArgument(a.name" in source and "for a in ARGUMENTS" in source  # declared from the table


def test_the_defaults_start_wave_sim_and_controller_in_lockstep_in_the_default_namespace():
    nodes = by_node({})
    assert set(nodes) == {"wave_node", "sim_node", "controller_node"}
    assert nodes["sim_node"].parameters == {"mode": "lockstep", "dof": 4, "duration": 0.0}
    assert nodes["controller_node"].parameters == {"use_sim_time": True}  # follows mode
    assert nodes["wave_node"].parameters["clock"] == "sim"
    assert all(not n.remaps for n in nodes.values())


def test_real_time_puts_the_controller_on_the_wall_clock_and_the_wave_node_on_the_simulators():
    nodes = by_node({"mode": "real_time"})
    assert nodes["sim_node"].parameters["mode"] == "real_time"
    assert nodes["controller_node"].parameters == {"use_sim_time": False}
    assert nodes["wave_node"].parameters["clock"] == "sim"  # the sim publishes /clock in real time too


def test_arguments_reach_their_nodes():
    nodes = by_node({"preset": "harmonic_seed", "seed": "7", "dof": "3", "duration": "60", "record": "/tmp/bag",
                     "clock_topic": "clock"})
    assert nodes["wave_node"].parameters == {"clock": "sim", "preset": "harmonic_seed", "seed": 7}
    assert nodes["sim_node"].parameters == {"mode": "lockstep", "dof": 3, "duration": 60.0}
    assert nodes["bag_record"].parameters["output"] == "/tmp/bag"
    assert all(n.remaps == {"/clock": "clock"} for n in nodes.values())


@pytest.mark.parametrize("name, value, words", [
    ("mode", "fast", "mode:='fast': must be one of lockstep, real_time"),
    ("preset", "nope", "preset:='nope': must be one of"),
    ("seed", "x", "seed:='x': must be an integer"),
    ("seed", "-2", "seed:=-2: must be >= -1"),
    ("dof", "5", "dof:='5': must be one of 3, 4"),
    ("duration", "-1", "duration:=-1: must be >= 0.0"),
    ("namespace", "rig 1", "namespace:='rig 1': must be a ROS namespace"),
    ("log_level", "loud", "log_level:='loud': must be one of debug, info, warn, error, fatal"),
])
def test_a_bad_value_is_refused_with_a_message_naming_it(name, value, words):
    with pytest.raises(LaunchArgumentError) as err:
        plan({name: value})
    assert words in str(err.value)


def test_every_preset_of_the_config_is_a_valid_preset_argument():
    for name in sea_state_names():
        assert by_node({"preset": name})["wave_node"].parameters["preset"] == name


def test_the_launch_file_starts_the_planned_executables_with_their_config_files():
    tree = ast.parse(LAUNCH.read_text())
    calls = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", None) == "Node"]
    assert len(calls) == 1  # one Node per planned node, in a loop over plan()
    kw = {k.arg for k in calls[0].keywords}
    assert {"package", "executable", "name", "namespace", "parameters", "remappings", "ros_arguments"} <= kw
    for exe, f in PARAMETER_FILES.items():
        assert (ROOT / "config" / f).is_file(), f"{exe}: config/{f} does not exist"
    assert {n.executable for n in plan({"record": "b"})} == EXECUTABLES


@pytest.mark.skipif(importlib.util.find_spec("launch") is None or importlib.util.find_spec("launch_ros") is None,
                    reason="launch and launch_ros have no PyPI wheels: checked by hand on a full ROS install")
def test_the_launch_description_declares_the_arguments():
    spec = importlib.util.spec_from_file_location("gyropto_launch", LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    declared = {a.name for a in description.get_launch_arguments()}
    assert declared == {a.name for a in ARGUMENTS}
