"""Device parameters: loaded from config/gyropto.yaml, derived inertias, errors that name key and range."""

import math

import pytest
import yaml

from gyropto_ros.config import ConfigError, config_dir
from gyropto_ros.model import load_device


def test_placeholder_device_has_the_physics_md_inertias():
    d = load_device()
    assert d.inertia_float == pytest.approx(40.0 + 0.03 + 0.05)
    assert d.inertia_gyro == pytest.approx(0.05)
    assert d.inertia_ring_free == pytest.approx(0.05 + 0.05)
    assert d.inertia_ring == pytest.approx(0.10 + 0.10 * 22.54 ** 2)
    assert d.stiffness_pitch == pytest.approx(1000 * 9.81 * math.pi * 0.25 ** 2, rel=1e-12)
    # K3 placeholder = K1 (to the 5 digits written in the file)
    assert d.stiffness_yaw == pytest.approx(d.stiffness_pitch, rel=1e-4)
    assert d.generator_location == "flywheel"


def test_every_placeholder_in_physics_md_table_is_marked_in_the_yaml():
    text = (config_dir() / "gyropto.yaml").read_text()
    for key in ("diameter", "lever_length", "inertia_float_lever", "stiffness_yaw", "inertia_flywheel_polar",
                "inertia_flywheel_diametral", "inertia_ring_polar", "inertia_ring_diametral", "generator_cg"):
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(key + ":"))
        assert "PLACEHOLDER" in line and "[" in line, line  # marked, with a unit


def _write(tmp_path, edit):
    data = yaml.safe_load((config_dir() / "gyropto.yaml").read_text())
    edit(data)
    p = tmp_path / "gyropto.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("section,key,value,message", [
    ("gyro", "gear_ratio", 0.5, r"gear_ratio = 0.5 in .*gyropto.yaml: must be > 1"),
    ("pto", "generator_cg", -1e-4, r"generator_cg = -0.0001 in .*: must be >= 0"),
    ("float", "diameter", "big", r"diameter = 'big' in .*: must be a number"),
    ("pto", "generator_location", "ring", r"generator_location = 'ring' in .*: must be one of flywheel, spin_shaft"),
    ("gyro", "inertia_flywheel_diametral", 0.2, r"inertia_flywheel_diametral = 0.2 .*must be < inertia_flywheel_polar"),
])
def test_bad_values_fail_at_load_naming_key_and_range(tmp_path, section, key, value, message):
    p = _write(tmp_path, lambda d: d[section].__setitem__(key, value))
    with pytest.raises(ConfigError, match=message):
        load_device(p)


def test_missing_key_fails_naming_it(tmp_path):
    p = _write(tmp_path, lambda d: d["water"].pop("density"))
    with pytest.raises(ConfigError, match=r"'density' missing in .*gyropto.yaml"):
        load_device(p)


def test_calibration_initial_ring_speed_is_range_checked(tmp_path):
    p = _write(tmp_path, lambda d: d["calibration"].__setitem__("initial_ring_speed", 5.0))
    with pytest.raises(ConfigError, match=r"initial_ring_speed = 5.0 in .*: must be <= 2"):
        load_device(p)


def test_calibration_names_the_seed_seas_of_sea_states_yaml():
    from gyropto_ros.waves import sea_state_names

    cal = load_device().calibration
    assert {cal.harmonic_sea, cal.two_harmonic_sea} <= set(sea_state_names())


def test_device_is_frozen():
    d = load_device()
    with pytest.raises(AttributeError):
        d.gear_ratio = 10.0
