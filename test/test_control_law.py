"""The semi-active c_c law (gyropto_ros/control/law.py): directions, gating, play, rate limit."""

import math

import numpy as np
import pytest

from gyropto_ros.control import Estimate, load_controller_config
from gyropto_ros.control.law import CouplingLaw

CONFIG = load_controller_config()
BASE = CONFIG.replace(law_speed_exponent=0.0, coupling_cc_nominal=0.05)  # speed-independent unless set


def estimate(spin=-70.0, fly=-69.0, slip_var=1e-4):
    return Estimate(spin, fly, fly - spin, 1e-4, 1e-4, slip_var)


def settle(law, spin=-70.0, fly=-69.0, seconds=60.0, dt=0.005, t0=0.0):
    t = t0
    out = None
    for _ in range(int(seconds / dt)):
        out = law.target(t, estimate(spin, fly))
        t += dt
    return out, t


@pytest.mark.parametrize("gain", [1.5, -1.5])
def test_speed_deficit_moves_the_target_by_the_sign_of_the_deficit_gain(gain):
    """The ring falling 10 % below its synchronous speed moves the target up for a positive
    law_deficit_gain and down for a negative one, by nominal·gain·deficit (within the play)."""
    cfg = BASE.replace(law_deficit_gain=gain, law_slip_gain=0.0)
    law = CouplingLaw(cfg)
    steady, t = settle(law)
    assert steady == pytest.approx(cfg.coupling_cc_nominal, abs=cfg.law_deadband + 1e-9)
    slow, t = settle(law, spin=-63.0, fly=-62.1, seconds=3 * cfg.law_fast_time, t0=t)
    deficit = law.state.terms["deficit"]
    assert 0.05 < deficit < 0.1
    expected = cfg.coupling_cc_nominal * (1 + gain * deficit)
    assert slow == pytest.approx(expected, abs=cfg.law_deadband + 1e-9)
    assert (slow - steady) * gain > 0


def test_slip_excess_raises_the_target_for_a_positive_slip_gain():
    cfg = BASE.replace(law_deficit_gain=0.0, law_slip_gain=10.0)
    law = CouplingLaw(cfg)
    steady_slip = cfg.generator_cg / (cfg.coupling_cc_nominal + cfg.generator_cg) * 70.0
    base, t = settle(law, spin=-70.0, fly=-70.0 + steady_slip)
    assert base == pytest.approx(cfg.coupling_cc_nominal, abs=cfg.law_deadband + 1e-6)
    high, _ = settle(law, spin=-70.0, fly=-70.0 + steady_slip + 3.5, seconds=1.0, t0=t)
    assert high > base + cfg.law_deadband


def test_untrusted_estimate_or_slow_flywheel_targets_the_safe_cc():
    cfg = BASE.replace(law_deficit_gain=3.0, coupling_cc_nominal=0.1)
    law = CouplingLaw(cfg)
    settle(law)
    assert law.target(100.0, estimate(slip_var=(2 * cfg.law_slip_std_max) ** 2)) == pytest.approx(
        cfg.coupling_cc_safe, abs=cfg.law_deadband + 1e-9)
    law = CouplingLaw(cfg)
    assert law.target(0.0, estimate(spin=-1.0, fly=-0.5)) == pytest.approx(cfg.coupling_cc_safe,
                                                                            abs=cfg.law_deadband + 1e-9)


def test_play_holds_the_target_against_wiggles_smaller_than_the_deadband():
    """Speed noise that moves the raw target by less than ±deadband leaves the held target constant."""
    cfg = BASE.replace(law_deficit_gain=1.0, law_deadband=0.004)
    law = CouplingLaw(cfg)
    _, t = settle(law)
    rng = np.random.default_rng(1)
    held = []
    for _ in range(2000):
        held.append(law.target(t, estimate(spin=-70.0 * (1 + 0.02 * rng.standard_normal()))))
        t += 0.005
    assert np.ptp(held) <= 2 * cfg.law_deadband + 1e-12
    assert np.count_nonzero(np.diff(held)) < 100  # not chattering


def test_rate_limit_caps_the_step_and_clamps_to_the_range():
    law = CouplingLaw(CONFIG)
    r = CONFIG.coupling_cc_rate_max
    assert law.limit(0.05, 0.2, 0.01) == pytest.approx(0.05 + r * 0.01)
    assert law.limit(0.05, 0.0, 0.01) == pytest.approx(0.05 - r * 0.01)
    assert law.limit(0.05, 0.06, -1.0) == 0.05
    assert law.limit(10.0, 10.0, 1.0) == CONFIG.coupling_cc_max
    assert not math.isnan(law.limit(0.05, 0.05, 0.0))


def test_synchronous_speed_scales_the_nominal_by_the_speed_exponent():
    """(reference / law_reference_speed) ** exponent: a device synchronised 10 % faster gets 1.1³ × nominal."""
    cfg = CONFIG.replace(law_speed_exponent=3.0, law_deficit_gain=0.0, law_deviation_gain=0.0,
                         law_slip_gain=0.0, law_deadband=0.0)
    base, _ = settle(CouplingLaw(cfg), spin=-cfg.law_reference_speed, fly=-cfg.law_reference_speed + 1.0)
    fast, _ = settle(CouplingLaw(cfg), spin=-1.1 * cfg.law_reference_speed, fly=-1.1 * cfg.law_reference_speed + 1)
    assert base == pytest.approx(cfg.coupling_cc_nominal, rel=1e-9)
    assert fast == pytest.approx(cfg.coupling_cc_nominal * 1.1**3, rel=1e-9)


def test_absolute_deviation_gain_softens_for_deficits_of_either_sign():
    cfg = BASE.replace(law_deficit_gain=0.0, law_deviation_gain=-5.0, law_deadband=0.0)
    law = CouplingLaw(cfg)
    _, t = settle(law)
    behind, t = settle(law, spin=-66.5, fly=-65.5, seconds=2.0, t0=t)
    law2 = CouplingLaw(cfg)
    _, t2 = settle(law2)
    ahead, _ = settle(law2, spin=-73.5, fly=-72.5, seconds=2.0, t0=t2)
    assert behind < cfg.coupling_cc_nominal and ahead < cfg.coupling_cc_nominal


def test_speed_scale_is_capped_so_a_fast_lock_cannot_run_the_coupling_away():
    cfg = CONFIG.replace(law_speed_exponent=3.0, law_speed_scale_max=1.5, law_deficit_gain=0.0, law_deadband=0.0)
    speed = 1.4 * cfg.law_reference_speed  # 1.4³ = 2.74 > 1.5
    capped, _ = settle(CouplingLaw(cfg), spin=-speed, fly=-speed + 1.0)
    assert capped == pytest.approx(cfg.coupling_cc_nominal * 1.5, rel=1e-9)


def test_a_target_below_the_range_holds_the_command_at_the_floor_not_a_deadband_above():
    """The play acts on the unclamped target: a target below coupling_cc_min settles at the minimum."""
    cfg = BASE.replace(law_deficit_gain=0.0, coupling_cc_nominal=CONFIG.coupling_cc_min, law_speed_exponent=1.0)
    law = CouplingLaw(cfg)
    low, _ = settle(law, spin=-35.0, fly=-34.5)  # speed scale 35 / 70.8: the raw target is half the floor
    assert law.state.terms["raw_target"] < 0.6 * cfg.coupling_cc_min
    assert low == pytest.approx(cfg.coupling_cc_min, abs=1e-12)


def feed_float(law, amplitude, seconds, t0=0.0, dt=0.005):
    t = t0
    for _ in range(int(seconds / dt)):
        law.observe_float(t, amplitude * math.sin(3.0 * t), 0.5 * amplitude * math.cos(3.0 * t))
        t += dt
    return t


@pytest.mark.parametrize("exponent", [1.0, 2.0])
def test_the_margin_factor_scales_the_target_with_the_float_tilt_and_the_controllers_rig_numbers(exponent):
    """Margin = Jp·RMS tilt / c_g; the target scales as (margin / reference) ** exponent: a sea twice as strong
    (float tilt × 2) gives 2**exponent times the target; a controller told a larger c_g, less."""
    cfg = BASE.replace(law_deficit_gain=0.0, coupling_cc_nominal=0.02, law_deadband=0.0,
                       law_margin_exponent=exponent, law_margin_reference=10.0)
    out = {}
    for amplitude in (0.1, 0.2):
        law = CouplingLaw(cfg)
        t = feed_float(law, amplitude, 5 * cfg.law_tilt_time)
        rms = amplitude * math.sqrt(0.5 + 0.125)
        assert law.margin() == pytest.approx(cfg.inertia_flywheel_polar * rms / cfg.generator_cg, rel=0.02)
        out[amplitude] = settle(law, seconds=1.0, t0=t)[0]
        assert out[amplitude] == pytest.approx(cfg.coupling_cc_nominal * (law.margin() / 10.0) ** exponent, rel=1e-6)
    assert out[0.2] / out[0.1] == pytest.approx(2.0 ** exponent, rel=0.03)
    law = CouplingLaw(cfg.replace(generator_cg=2 * cfg.generator_cg))
    t = feed_float(law, 0.2, 5 * cfg.law_tilt_time)
    assert settle(law, seconds=1.0, t0=t)[0] == pytest.approx(out[0.2] / 2.0 ** exponent, rel=0.03)


def test_without_float_angles_the_margin_factor_is_one():
    cfg = BASE.replace(law_deficit_gain=0.0, law_deadband=0.0, law_margin_exponent=2.0)
    law = CouplingLaw(cfg)
    for k in range(4000):
        law.observe_float(k * 0.005, float("nan"), None)
    assert math.isnan(law.margin()) and law.margin_factor() == 1.0
    assert settle(law)[0] == pytest.approx(cfg.coupling_cc_nominal)


def run_lock(law, phase, seconds, t0=0.0, dt=0.005, omega=math.pi, tilt=0.1):
    """A float tilt co-rotating with a ring that turns backwards (ψ̇ = −ω, θ̇ < 0 as in the estimates here) at
    the lock phase ``phase`` [rad]: the utilisation is −sin(phase)."""
    t, out = t0, None
    for _ in range(int(seconds / dt)):
        ring = -omega * t
        z = tilt * complex(math.cos(phase - ring), math.sin(phase - ring))
        law.observe_float(t, z.real + 0.02, z.imag, ring)
        out = law.target(t, estimate())
        t += dt
    return out, t


@pytest.mark.parametrize("utilisation", [0.5, 0.95])
def test_the_lock_utilisation_factor_stiffens_with_margin_and_softens_near_the_fold(utilisation):
    """d ln(factor)/dt = gain · (reference − utilisation peak): below the reference the target grows, above it
    shrinks, at the integrated rate."""
    cfg = BASE.replace(law_deficit_gain=0.0, coupling_cc_nominal=0.02, law_deadband=0.0, coupling_cc_max=1.0,
                       law_utilisation_gain=0.02, law_utilisation_reference=0.85, law_margin_exponent=0.0)
    law = CouplingLaw(cfg)
    _, t = run_lock(law, -math.asin(utilisation), cfg.law_tilt_time + 10.0)  # the statistics fill up
    assert law.utilisation(-70.0) == pytest.approx(utilisation, abs=0.03)  # the exponential filters leave a ripple
    start = law.state.utilisation_factor
    out, _ = run_lock(law, -math.asin(utilisation), 20.0, t0=t)
    expected = start * math.exp(cfg.law_utilisation_gain * 20.0 * (0.85 - utilisation))
    assert law.state.utilisation_factor == pytest.approx(expected, rel=0.02)
    assert out == pytest.approx(cfg.coupling_cc_nominal * law.state.utilisation_factor, rel=1e-6)
    assert (out > cfg.coupling_cc_nominal) == (utilisation < 0.85)


def test_the_lock_utilisation_factor_is_bounded_and_off_costs_nothing():
    cfg = BASE.replace(law_deficit_gain=0.0, coupling_cc_nominal=0.02, law_deadband=0.0, coupling_cc_max=1.0,
                       law_utilisation_gain=1.0, law_utilisation_factor_min=0.5, law_utilisation_factor_max=2.0,
                       law_margin_exponent=0.0)
    law = CouplingLaw(cfg)
    run_lock(law, -math.asin(0.2), 40.0)
    assert law.state.utilisation_factor == 2.0
    run_lock(law, -math.asin(0.999), 40.0, t0=40.0)
    assert law.state.utilisation_factor == 0.5
    # utilisation gain 0 (the configured default) and no margin factor: no float statistics kept at all
    off = CouplingLaw(BASE.replace(law_deficit_gain=0.0, law_deadband=0.0, law_margin_exponent=0.0))
    out, _ = run_lock(off, -math.asin(0.2), 20.0)
    assert off.state.lock_phasor == (0.0, 0.0) and off.state.tilt_stamp is None
    assert out == pytest.approx(BASE.coupling_cc_nominal)


@pytest.mark.parametrize("utilisation", [0.5, 0.95])
def test_the_proportional_utilisation_factor_follows_the_lock_phase_at_once(utilisation):
    """exp(proportional · (reference − U)): stiffer while the lock has margin, softer near its fold, with no
    integration (the same U gives the same factor at any time)."""
    cfg = BASE.replace(law_deficit_gain=0.0, coupling_cc_nominal=0.02, law_deadband=0.0, coupling_cc_max=1.0,
                       law_utilisation_proportional=2.0, law_utilisation_reference=0.85, law_margin_exponent=0.0)
    law = CouplingLaw(cfg)
    _, t = run_lock(law, -math.asin(utilisation), cfg.law_tilt_time + 10.0)
    u = law.utilisation(-70.0)
    assert u == pytest.approx(utilisation, abs=0.03)
    out, _ = run_lock(law, -math.asin(utilisation), 20.0, t0=t)
    assert law.state.utilisation_factor == 1.0  # no integral part
    factor = out / cfg.coupling_cc_nominal
    assert factor == pytest.approx(math.exp(2.0 * (0.85 - law.utilisation(-70.0))), rel=1e-6)
    assert (factor > 1.0) == (utilisation < 0.85)
