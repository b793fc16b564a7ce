"""waves.Sea: the component sum, its ramp, the complex-amplitude convention and the constructors."""

import json
import math

import numpy as np
import pytest

from gyropto_ros.config import ConfigError
from gyropto_ros.waves import Sea, harmonics, regular


def test_regular_wave_from_period_is_a_cos_omega_t():
    sea = regular(2.0, 0.1)
    t = np.linspace(0.0, 10.0, 101)
    assert sea.omega[0] == pytest.approx(math.pi, rel=1e-15)
    np.testing.assert_allclose(sea.elevation(t), 0.1 * np.cos(math.pi * t), atol=1e-15)
    assert sea.peak_frequency == pytest.approx(math.pi, rel=1e-15)


def test_regular_from_omega_equals_regular_from_period():
    a = regular(2.0, 0.1, 0.3)
    b = regular(omega=math.pi, amplitude=0.1, phase=0.3)
    t = np.linspace(0.0, 5.0, 51)
    np.testing.assert_allclose(a.elevation(t), b.elevation(t), atol=1e-15)


def test_two_harmonic_sum_matches_the_closed_form():
    sea = harmonics([(math.pi, 0.10, 0.0), (0.8 * math.pi, 0.08, 0.7)])
    t = np.linspace(0.0, 20.0, 1001)
    expected = 0.10 * np.cos(math.pi * t) + 0.08 * np.cos(0.8 * math.pi * t + 0.7)
    np.testing.assert_allclose(sea.elevation(t), expected, atol=1e-14)
    assert sea.peak_frequency == pytest.approx(math.pi)


def test_complex_amplitudes_follow_the_exp_minus_i_omega_t_convention():
    sea = harmonics([(1.3, 0.05, 0.4), (2.9, 0.02, -2.0), (4.1, 0.01, 3.0)], ramp_duration=3.0)
    t = np.linspace(-1.0, 12.0, 300)
    eta_hat = sea.complex_amplitudes()
    via_complex = sea.ramp(t) * np.real(np.exp(-1j * np.outer(t, sea.omega)) @ eta_hat)
    np.testing.assert_allclose(sea.elevation(t), via_complex, atol=1e-15)
    np.testing.assert_allclose(eta_hat, sea.amplitude * np.exp(-1j * sea.phase), atol=0)


def test_cosine_ramp_goes_from_zero_to_one_over_its_duration():
    sea = regular(2.0, 0.1, ramp_duration=4.0)
    assert sea.ramp(-1.0) == 0.0
    assert sea.ramp(0.0) == 0.0
    assert sea.ramp(2.0) == pytest.approx(0.5, abs=1e-15)
    assert sea.ramp(4.0) == 1.0
    assert sea.ramp(100.0) == 1.0
    r = sea.ramp(np.linspace(0.0, 4.0, 401))
    assert np.all(np.diff(r) >= 0.0)
    assert sea.elevation(0.0) == 0.0


def test_no_ramp_means_unit_ramp_also_before_time_zero():
    sea = regular(2.0, 0.1)
    assert sea.ramp(-5.0) == 1.0
    assert sea.elevation(-1.0) == pytest.approx(-0.1, abs=1e-15)


def test_elevation_keeps_the_shape_of_its_argument_and_blocks_give_the_same_values():
    sea = Sea(omega=np.linspace(0.5, 6.0, 300), amplitude=np.full(300, 1e-3), phase=np.linspace(0, 6, 300))
    t = np.linspace(0.0, 100.0, 12_000)  # more than one evaluation block
    whole = sea.elevation(t)
    piecewise = np.concatenate([sea.elevation(t[:5000]), sea.elevation(t[5000:])])
    np.testing.assert_allclose(whole, piecewise, atol=1e-15)
    assert sea.elevation(t.reshape(3, -1)).shape == (3, 4000)
    assert isinstance(sea.elevation(1.0), float)


def test_describe_is_json_and_carries_every_component():
    sea = harmonics([(math.pi, 0.10, 0.0), (0.8 * math.pi, 0.08, 0.7)], name="two_harmonic")
    d = json.loads(json.dumps(sea.describe()))
    assert d["name"] == "two_harmonic"
    assert d["n_components"] == 2
    rebuilt = Sea(d["omega"], d["amplitude"], d["phase"], d["ramp_duration"], d["peak_frequency"])
    t = np.linspace(0.0, 10.0, 50)
    np.testing.assert_array_equal(rebuilt.elevation(t), sea.elevation(t))


def test_sea_is_frozen_and_its_arrays_are_read_only():
    sea = regular(2.0, 0.1)
    with pytest.raises(AttributeError):
        sea.name = "x"
    with pytest.raises(ValueError):
        sea.amplitude[0] = 1.0


@pytest.mark.parametrize("kwargs, word", [
    (dict(omega=[1.0, 2.0], amplitude=[0.1], phase=[0.0, 0.0]), "equal lengths"),
    (dict(omega=[0.0], amplitude=[0.1], phase=[0.0]), "omega"),
    (dict(omega=[1.0], amplitude=[-0.1], phase=[0.0]), "amplitude"),
    (dict(omega=[1.0], amplitude=[np.nan], phase=[0.0]), "finite"),
    (dict(omega=[1.0], amplitude=[0.1], phase=[0.0], ramp_duration=-1.0), "ramp_duration"),
])
def test_invalid_components_are_refused_with_the_field_named(kwargs, word):
    with pytest.raises(ConfigError, match=word):
        Sea(**kwargs)
