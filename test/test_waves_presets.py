"""config/sea_states.yaml: the presets the simulator, the batch runs and wave_node share."""

import math

import numpy as np
import pytest
import yaml

from gyropto_ros.config import ConfigError, config_path
from gyropto_ros.waves import DEFAULT_PRESET, load_sea_state, sea_state_names


def test_every_preset_loads_and_the_default_is_a_lab_jonswap_sea():
    names = sea_state_names()
    assert DEFAULT_PRESET == "jonswap_default" and DEFAULT_PRESET in names
    for name in names:
        assert load_sea_state(name).name == name
    default = load_sea_state(DEFAULT_PRESET).describe()
    assert (default["kind"], default["hs"], default["tp"], default["gamma"]) == ("jonswap", 0.1, 2.0, 3.3)


DESIGN_SEAS = ("jonswap_design",)  # the main job's sea: strong enough to synchronise the placeholder device


def test_spectral_presets_are_lab_scale_with_at_least_200_components():
    spectral = [load_sea_state(n) for n in sea_state_names()]
    spectral = [s for s in spectral if s.info["kind"] in ("jonswap", "pierson_moskowitz")]
    lab = [s for s in spectral if s.name not in DESIGN_SEAS]
    assert sum(s.info["kind"] == "jonswap" for s in lab) >= 5
    for sea in lab:
        info = sea.info
        assert 0.05 <= info["hs"] <= 0.2 and 1.6 <= info["tp"] <= 2.5 and 1.0 <= info["gamma"] <= 3.3, sea.name
    for sea in spectral:
        assert sea.n_components >= 200
        assert sea.significant_height() == pytest.approx(sea.info["hs"], rel=0.01)
        assert sea.peak_frequency == 2 * math.pi / sea.info["tp"]


def test_harmonic_seed_is_the_papers_regular_wave():
    sea = load_sea_state("harmonic_seed")
    t = np.linspace(0.0, 20.0, 401)
    np.testing.assert_allclose(sea.elevation(t), 0.1 * np.cos(math.pi * t), atol=1e-15)


def test_two_harmonic_is_a_cos_pi_t_plus_a2_cos_0_8_pi_t_plus_0_7():
    entry = yaml.safe_load(config_path("sea_states.yaml").read_text())["sea_states"]["two_harmonic"]
    a2 = entry["components"][1]["amplitude"]  # a calibration value (docs/model.md §9)
    sea = load_sea_state("two_harmonic")
    t = np.linspace(0.0, 20.0, 401)
    expected = 0.10 * np.cos(math.pi * t) + a2 * np.cos(0.8 * math.pi * t + 0.7)
    np.testing.assert_allclose(sea.elevation(t), expected, atol=1e-14)


def test_seed_argument_overrides_the_preset_seed_and_is_ignored_by_regular_seas():
    a = load_sea_state("jonswap_default")
    b = load_sea_state("jonswap_default", seed=a.info["seed"])
    c = load_sea_state("jonswap_default", seed=a.info["seed"] + 1)
    assert np.array_equal(a.phase, b.phase) and not np.array_equal(a.phase, c.phase)
    assert np.array_equal(a.amplitude, c.amplitude)
    assert np.array_equal(load_sea_state("harmonic_seed", seed=5).phase, load_sea_state("harmonic_seed").phase)


def test_jonswap_presets_ramp_in_from_still_water():
    sea = load_sea_state("jonswap_default")
    assert sea.ramp_duration == 10.0
    assert sea.elevation(0.0) == 0.0


def test_unknown_preset_names_the_known_ones():
    with pytest.raises(ConfigError, match="'nope' is not in .*sea_states.yaml: known presets are harmonic_seed"):
        load_sea_state("nope")


@pytest.mark.parametrize("entry, words", [
    ({"kind": "jonswap", "hs": 0.1, "tp": 2.0, "gamma": 9.0}, ["sea_states.bad", "gamma = 9.0", "<= 7.0"]),
    ({"kind": "jonswap", "hs": 0.1, "tp": 2.0, "gamma": 3.3, "n_components": 50}, ["n_components = 50", ">= 200"]),
    ({"kind": "wavy"}, ["kind = 'wavy'", "regular"]),
    ({"kind": "regular", "amplitude": 0.1}, ["exactly one of 'period'"]),
    ({"kind": "harmonics", "components": [{"period": 2.0}]}, ["components[0]", "'amplitude' missing"]),
])
def test_bad_preset_entries_name_the_file_preset_and_key(tmp_path, entry, words):
    p = tmp_path / "seas.yaml"
    p.write_text(yaml.safe_dump({"sea_states": {"bad": entry}}))
    with pytest.raises(ConfigError) as info:
        load_sea_state("bad", path=p)
    for word in words:
        assert word in str(info.value)
    assert "seas.yaml" in str(info.value)
