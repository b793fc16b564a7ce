"""The model's validity limits (model.validity) and the same flag in the simulator's diagnostics."""

import math

import numpy as np
import pytest
from sim_helpers import feed, make_core

from gyropto_ros.levels import OK, WARN
from gyropto_ros.model.validity import MAX_ANGLE, MAX_DRAFT_FRACTION, float_motion


def test_significant_amplitude_is_two_sigma_and_heave_is_lever_times_pitch():
    t = np.linspace(0.0, 100.0, 20001)
    pitch = 0.1 * np.sin(np.pi * t)
    m = float_motion(pitch, 0.05 * np.cos(np.pi * t), np.zeros_like(t), lever=2.0, radius=1.0)
    assert m.pitch_significant == pytest.approx(2 * 0.1 / math.sqrt(2), rel=1e-3)  # σ of a sine = A/√2
    assert m.pitch_peak == pytest.approx(0.1, rel=1e-6)
    assert m.yaw_significant == pytest.approx(0.1 / math.sqrt(2), rel=1e-3)
    assert m.heave_significant == pytest.approx(2.0 * m.pitch_significant, rel=1e-9)
    assert m.valid and m.problems() == []


def test_a_float_riding_the_wave_keeps_its_draft():
    t = np.linspace(0.0, 50.0, 5001)
    eta = 0.3 * np.sin(2.0 * t)
    m = float_motion(eta / 1.0, np.zeros_like(t), eta, lever=1.0, radius=0.25)
    assert m.heave_significant > 0.4 and m.draft_significant == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("which", ["pitch", "yaw", "draft"])
def test_each_limit_flags_just_beyond_it_and_not_just_inside(which):
    rng = np.random.default_rng(1)
    base = rng.standard_normal(4000)
    base /= np.std(base)  # σ = 1 exactly
    zero = np.zeros_like(base)
    for factor, flagged in ((0.98, False), (1.02, True)):
        if which == "draft":
            sigma = factor * MAX_DRAFT_FRACTION * 0.25 / 2  # 2σ = factor × R/2
            m = float_motion(zero, zero, sigma * base, lever=1.0, radius=0.25)
        else:
            sigma = factor * MAX_ANGLE / 2
            m = float_motion(sigma * base if which == "pitch" else zero, sigma * base if which == "yaw" else zero,
                             sigma * base if which == "pitch" else zero, lever=1.0, radius=0.25)
        assert m.valid is not flagged, (which, factor, m.problems())
        if flagged:
            assert len(m.problems()) == 1 and (which if which != "draft" else "surface") in m.problems()[0]


def test_sim_diagnostics_raise_the_flag_when_the_float_swings_beyond_the_limits():
    core = make_core()
    feed(core, 5.0, eta=lambda t: 0.0)
    for _ in range(4):
        core.step()
    rng = np.random.default_rng(2)
    for _ in range(12):
        core.x[0] = 0.01 * rng.standard_normal()
        level, message, values = core.diagnostics()
    assert values["model_valid"] is True and level == OK, message
    assert float(values["float_pitch_significant_deg"]) < 2.0
    for k in range(200):  # fills the window with ±0.4 rad swings: 2σ ≈ 0.56 rad = 32°
        core.x[0] = 0.4 * (1 if k % 2 else -1)
        level, message, values = core.diagnostics()
    assert level == WARN and values["model_valid"] is False
    assert "outside the model's assumptions" in message and "pitch" in message
    assert float(values["float_pitch_significant_deg"]) == pytest.approx(math.degrees(0.8), rel=0.01)
