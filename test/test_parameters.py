"""One schema per node (gyropto_ros/parameters.py): it names exactly the parameters of the node's YAML and of
the configuration it feeds, every default of the YAML lies in its range, and the tables of
docs/interfaces.md are the ones the schema and the YAML make."""

import dataclasses
from pathlib import Path

import pytest

from gyropto_ros import parameters
from gyropto_ros.config import ConfigError, ros_parameters
from gyropto_ros.control.config import NODE_KEYS, ControllerConfig
from gyropto_ros.sim.config import SimConfig

DOCS = Path(__file__).resolve().parents[1] / "docs" / "interfaces.md"
SENSOR_KEYS = {"encoder_counts", "position_noise", "velocity_noise", "sensor_seed"}


def names(schema) -> set[str]:
    return {p.name for p in schema}


@pytest.mark.parametrize("node", sorted(parameters.NODES))
def test_the_schema_names_exactly_the_parameters_of_the_yaml(node):
    schema = parameters.NODES[node]
    derived = {p.name for p in schema if p.derived}
    yaml = set(ros_parameters(parameters.PARAMETER_FILES[node], node))
    assert names(schema) - derived == yaml, (names(schema) - derived - yaml, yaml - names(schema))
    assert not derived & yaml  # a default comes from one place
    assert len(schema) == len(names(schema))  # no name twice


@pytest.mark.parametrize("node", sorted(parameters.NODES))
def test_every_default_lies_in_its_range(node):
    parameters.check(parameters.NODES[node], ros_parameters(parameters.PARAMETER_FILES[node], node), node)


def test_the_controller_schema_is_the_node_shell_and_every_controller_config_field():
    fields = {f.name for f in dataclasses.fields(ControllerConfig)}
    assert names(parameters.CONTROLLER) == fields | set(NODE_KEYS)
    assert not fields & set(NODE_KEYS)
    # what may change at run time is what the core takes at run time: every ControllerConfig key
    assert {p.name for p in parameters.CONTROLLER if p.dynamic} == fields


def test_the_sim_schema_is_the_sim_config_and_its_defaults_are_the_yaml():
    fields = {f.name for f in dataclasses.fields(SimConfig)} - {"sensor", "source"}
    assert names(parameters.SIM) == fields | SENSOR_KEYS
    yaml = ros_parameters("sim.yaml", "sim_node")
    defaults = SimConfig()
    for key, value in yaml.items():
        if key not in SENSOR_KEYS:
            assert getattr(defaults, key) == value, key


def test_a_value_out_of_range_names_the_parameter_the_value_and_the_range():
    with pytest.raises(ConfigError, match=r"^control_rate = -5.0 in here: must be > 0$"):
        parameters.check(parameters.SIM, {"control_rate": -5.0}, "here")
    with pytest.raises(ConfigError, match=r"^mode = 'fast' in here: must be one of lockstep, real_time$"):
        parameters.check(parameters.SIM, {"mode": "fast"}, "here")
    with pytest.raises(ConfigError, match=r"^encoder_counts = \[4096\] in here: must be a list of 5 entries$"):
        parameters.check(parameters.SIM, {"encoder_counts": [4096]}, "here")


def test_the_docs_tables_are_the_schema_and_the_yaml():
    text = DOCS.read_text(encoding="utf-8")
    assert parameters.render_docs(text) == text, (
        "docs/interfaces.md is out of date: python -m gyropto_ros.parameters --write docs/interfaces.md")


def test_the_docs_check_fails_on_a_stale_table(tmp_path, capsys):
    stale = tmp_path / "interfaces.md"
    stale.write_text(DOCS.read_text(encoding="utf-8").replace("| `control_rate` | double | 200.0 |",
                                                              "| `control_rate` | double | 100.0 |"))
    assert parameters.main([str(stale)]) == 1
    assert "differ" in capsys.readouterr().err
    assert parameters.main([str(stale), "--write"]) == 0
    assert stale.read_text(encoding="utf-8") == DOCS.read_text(encoding="utf-8")


def test_a_docs_file_without_the_markers_is_refused():
    with pytest.raises(ConfigError, match="no table of controller_node"):
        parameters.render_docs("# nothing here\n")
