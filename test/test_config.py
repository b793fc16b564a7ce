import pytest

from gyropto_ros.config import ConfigError, config_dir, load_yaml, number


def test_config_dir_is_the_source_tree_when_run_from_a_checkout():
    assert (config_dir() / "controller.yaml").is_file()


def test_number_error_names_key_value_file_and_range():
    with pytest.raises(ConfigError, match=r"coupling_cc_max = -1.0 in config/controller.yaml: must be > 0"):
        number({"coupling_cc_max": -1.0}, "coupling_cc_max", "config/controller.yaml", gt=0)


@pytest.mark.parametrize("value, message", [
    (float("nan"), "k = nan in f.yaml: must be finite"),
    (float("inf"), "k = inf in f.yaml: must be finite"),
    ("abc", "k = 'abc' in f.yaml: must be a number"),
    (True, "k = True in f.yaml: must be a number"),  # a YAML boolean is not a number
    (None, "'k' missing in f.yaml"),
])
def test_number_rejects_non_finite_or_non_numbers_with_the_exact_reason(value, message):
    with pytest.raises(ConfigError) as err:
        number({"k": value}, "k", "f.yaml")
    assert str(err.value) == message


def test_missing_file_and_bad_yaml_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_yaml(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_yaml(bad)
