"""The sensor model of joint_states: encoder quantisation and seeded Gaussian noise."""

import math

import numpy as np
import pytest

from gyropto_ros.config import ConfigError
from gyropto_ros.model.sensors import SensorConfig, SensorModel, quantise


def test_quantised_position_is_a_whole_count_within_half_a_count_of_the_truth():
    counts = [4096, 1024, 2048, 0, 360]
    rng = np.random.default_rng(3)
    for _ in range(200):
        angle = rng.uniform(-50, 50, 5)
        q = quantise(angle, counts)
        for a, m, c in zip(angle, q, counts, strict=True):
            if c == 0:
                assert m == a
                continue
            res = 2 * math.pi / c
            assert abs(m - a) <= res / 2 + 1e-12
            assert abs(m / res - round(m / res)) < 1e-9


def test_ideal_sensor_returns_the_truth():
    model = SensorModel(SensorConfig.ideal(5))
    p, v = np.arange(5.0) * 0.3, np.arange(5.0) - 2
    mp, mv = model.measure(p, v)
    np.testing.assert_array_equal(mp, p)
    np.testing.assert_array_equal(mv, v)


def test_same_seed_gives_identical_measurements_and_another_seed_differs():
    def stream(seed):
        model = SensorModel(SensorConfig((4096,) * 5, (1e-3,) * 5, (0.05,) * 5, seed))
        return np.array([np.concatenate(model.measure(np.full(5, 0.1 * k), np.full(5, 3.0))) for k in range(50)])

    np.testing.assert_array_equal(stream(7), stream(7))
    assert np.max(np.abs(stream(7) - stream(8))) > 1e-3


def test_velocity_noise_has_the_configured_standard_deviation_and_no_bias():
    sigma = np.array([0.0, 0.01, 0.1, 0.5, 2.0])
    model = SensorModel(SensorConfig((0,) * 5, (0.0,) * 5, tuple(sigma), seed=1))
    v = np.array([model.measure(np.zeros(5), np.full(5, 10.0))[1] for _ in range(20000)])
    np.testing.assert_allclose(v.std(axis=0), sigma, rtol=0.03)
    assert np.all(np.abs(v.mean(axis=0) - 10.0) <= 4 * sigma / math.sqrt(20000) + 1e-12)


def test_position_noise_spreads_readings_over_neighbouring_counts():
    res = 2 * math.pi / 1024
    model = SensorModel(SensorConfig((1024,), (2 * res,), (0.0,), seed=2))
    p = np.array([model.measure([0.0], [0.0])[0][0] for _ in range(5000)])
    assert np.std(p) == pytest.approx(2 * res, rel=0.1)
    assert len(np.unique(np.round(p / res))) >= 7


def test_mismatched_lengths_and_negative_values_are_config_errors_naming_the_parameter():
    with pytest.raises(ConfigError, match="velocity_noise"):
        SensorConfig((4096,) * 5, (0.0,) * 5, (0.0,) * 4, 0, "config/sim.yaml")
    with pytest.raises(ConfigError, match=r"encoder_counts = -1 in config/sim.yaml: must be >= 0"):
        SensorConfig((-1,), (0.0,), (0.0,), 0, "config/sim.yaml")
    with pytest.raises(ConfigError, match="position_noise"):
        SensorConfig((1,), (-1e-3,), (0.0,), 0, "config/sim.yaml")
