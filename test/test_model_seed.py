"""Seed reproduction (docs/model.md §9) with the calibration of config/gyropto.yaml and the sea presets
of config/sea_states.yaml: the three seed targets hold together."""

import numpy as np
import pytest

from gyropto_ros import metrics
from gyropto_ros.jobs.reproduce import check_targets, seed_run, seed_sea, summarize
from gyropto_ros.model import SpectralExcitation, load_device, load_hydrodynamics

DEVICE = load_device()
HYDRO = load_hydrodynamics(DEVICE)


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name, dof, kind, duration in (("3dof_harmonic", 3, "harmonic", 200.0),
                                      ("3dof_two_harmonic", 3, "two_harmonic", 300.0),
                                      ("4dof_two_harmonic", 4, "two_harmonic", 300.0)):
        sea = seed_sea(kind, DEVICE)
        result = seed_run(dof, sea, duration, DEVICE, HYDRO, SpectralExcitation(HYDRO, sea))
        out[name] = (result, summarize(result, sea.peak_frequency), sea)
    return out


def test_calibrated_two_harmonic_sea_is_the_documented_one():
    sea = seed_sea("two_harmonic", DEVICE)
    np.testing.assert_allclose(sea.omega, [np.pi, 0.8 * np.pi], rtol=1e-12)
    np.testing.assert_allclose(sea.amplitude, [0.10, 0.08])
    np.testing.assert_allclose(sea.phase, [0.0, 0.7])
    assert sea.peak_frequency == pytest.approx(np.pi)
    assert DEVICE.generator_cg == pytest.approx(8.0e-4)


def test_harmonic_3dof_locks_ring_and_flywheel_with_small_power_ripple(runs):
    _, s, _ = runs["3dof_harmonic"]
    assert s["ring_speed_mean"] == pytest.approx(3.14, abs=0.02)
    assert s["flywheel_speed_mean"] == pytest.approx(70.82, abs=0.5)
    assert s["power_ripple"] < 0.05
    assert s["power_mean"] > 1.0  # W: it generates
    assert all(ok for _, ok in check_targets("3dof_harmonic", s))


def test_two_harmonic_3dof_loses_sync_near_50_s_and_the_flywheel_runs_down(runs):
    result, s, sea = runs["3dof_two_harmonic"]
    assert s["sync_lost_at"] == pytest.approx(50.0, abs=15.0)
    # in sync (at ω0) before the loss, running down after it
    t = result.t
    early = (t > 10.0) & (t < 30.0)
    assert abs(np.mean(result.flywheel_speed[early])) == pytest.approx(70.82, rel=0.05)
    assert s["flywheel_speed_mean"] < 0.25 * 70.82
    assert np.mean(result.generator_power[t > 240]) < 0.1 * np.mean(result.generator_power[early])
    assert metrics.loss_of_sync_time(t, result.ring_speed, sea.peak_frequency) == s["sync_lost_at"]


def test_two_harmonic_4dof_keeps_sync_for_300_s_with_positive_mean_power(runs):
    result, s, _ = runs["4dof_two_harmonic"]
    assert result.t[-1] == pytest.approx(300.0)
    assert s["sync_lost_at"] is None
    assert s["sync_retention"] > 0.99
    assert s["ring_speed_mean"] == pytest.approx(np.pi, rel=0.01)
    assert s["power_mean"] > 1.0 and s["power_mean_run"] > 1.0
