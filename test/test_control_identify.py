"""The online identification of Jp and c_g (control/identify.py) and its use in the law's lock margin."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from gyropto_ros.control import load_controller_config
from gyropto_ros.control.identify import PlantIdentifier, check_rates, slope_weights
from gyropto_ros.control.law import CouplingLaw

JP, CG, N = 0.08, 9.6e-4, 22.54
COUNT = 2 * math.pi / 4096  # an encoder's quantum [rad]


def wrapped(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def quantised(angle: float) -> float:
    return COUNT * round(angle / COUNT)


def flywheel_stream(duration=60.0, rate=200.0, sub=5, lag=0.6):
    """Samples (stamp, positions, applied c_c) of a flywheel that obeys Jp d(ϑ̇ + u)/dt = −c_g ϑ̇ − c_c (ϑ̇ − θ̇)
    under a given spin axis θ̇(t) and c_c schedule, with the float's orbit locked to the ring as in the device
    (φ1 = A cos(ψ + lag), φ3 = −A sin(ψ + lag), so u = −A ψ̇ cos(lag) − Ȧ sin(lag) has a slow part that moves
    with the wave groups); angles quantised, the ring's, the spin axis's and the flywheel's wrapped, as encoders
    report them."""
    dt = 1.0 / (rate * sub)
    psi, theta, fly, fly_rate = 0.0, 0.0, 0.0, 68.0

    def drive(t):
        spin_rate = 70.0 + 4.0 * math.sin(0.4 * t) + 2.0 * math.sin(1.3 * t)
        # A and Ȧ: the orbit grows with the wave groups that speed the ring up
        size, growth = 0.2 * (1 + 0.5 * math.sin(0.4 * t)), 0.2 * 0.5 * 0.4 * math.cos(0.4 * t)
        cc = 0.01 + 0.006 * (int(t / 7.0) % 3)  # a command that moves every 7 s
        return spin_rate, size, growth, cc

    def u_of(t):
        spin_rate, size, growth, _ = drive(t)
        return -size * spin_rate / N * math.cos(lag) - growth * math.sin(lag)

    out, t = [], 0.0
    for k in range(int(duration * rate)):
        for _ in range(sub):  # d(ϑ̇ + u)/dt = ... stepped as ϑ̇ + u, then ϑ̇ recovered
            spin_rate, _, _, cc = drive(t)
            absolute = fly_rate + u_of(t) + dt * (-CG * fly_rate - cc * (fly_rate - spin_rate)) / JP
            theta += dt * spin_rate
            psi += dt * spin_rate / N
            fly += dt * fly_rate
            t += dt
            fly_rate = absolute - u_of(t)
        _, size, _, cc = drive(t - dt)
        pitch, yaw = size * math.cos(psi + lag), -size * math.sin(psi + lag)
        positions = (quantised(pitch), quantised(yaw), wrapped(quantised(psi)), wrapped(quantised(theta)),
                     wrapped(quantised(fly)))
        out.append(((k + 1) / rate, positions, cc))
    return out


@pytest.fixture(scope="module")
def stream():
    return flywheel_stream()


def identified(samples, window=2.0, memory=120.0, scale=1.0, no_float=False):
    ident = PlantIdentifier(window, memory)
    for stamp, positions, cc in samples:
        if no_float:
            positions = (0.0, 0.0) + tuple(positions[2:])
        ident.observe(stamp, positions, scale * cc)
    return ident


def test_the_identifier_finds_jp_and_cg_from_wrapped_quantised_encoders(stream):
    ident = identified(stream)
    jp, cg = ident.estimate()
    assert jp == pytest.approx(JP, rel=0.02) and cg == pytest.approx(CG, rel=0.02)
    assert ident.weight == pytest.approx(120.0 * (1 - math.exp(-58.0 / 120.0)), rel=0.05)  # forgotten alike


def test_without_the_float_term_the_identification_is_biased(stream):
    jp, _ = identified(stream).estimate()
    blind, _ = identified(stream, no_float=True).estimate()  # the float's angles read as 0
    assert abs(blind / JP - 1) > 0.04 > 10 * abs(jp / JP - 1)


def test_a_miscalibrated_driver_scales_both_and_leaves_their_ratio(stream):
    jp, cg = identified(stream, scale=1 / 1.2).estimate()  # the driver applies 1.2 × the command
    assert jp == pytest.approx(JP / 1.2, rel=0.02) and cg == pytest.approx(CG / 1.2, rel=0.02)
    assert jp / cg == pytest.approx(JP / CG, rel=0.02)


def test_a_gap_in_the_stream_starts_it_again_and_loses_no_row_to_a_false_wrap(stream):
    ident = PlantIdentifier(2.0, 120.0)
    for stamp, positions, cc in stream:
        if 20.0 < stamp < 20.5:  # half a second without samples: the flywheel turned ~35 rad unseen
            continue
        ident.observe(stamp, positions, cc)
    jp, cg = ident.estimate()
    assert jp == pytest.approx(JP, rel=0.02) and cg == pytest.approx(CG, rel=0.02)


def test_no_rows_no_estimate_and_the_law_keeps_the_configured_lever_until_enough_data(stream):
    assert PlantIdentifier(2.0, 120.0).estimate() is None
    config = load_controller_config().replace(law_identify_window=2.0, law_identify_min_time=20.0)
    law = CouplingLaw(config)
    configured = config.inertia_flywheel_polar / config.generator_cg
    levers = []
    for stamp, positions, cc in stream:
        law.observe_plant(stamp, positions, cc)
        levers.append((stamp, law.lever()))
    assert all(lever == configured for stamp, lever in levers if stamp < 20.0)
    assert levers[-1][1] == pytest.approx(JP / CG, rel=0.02) and JP / CG != pytest.approx(configured, rel=0.05)
    off = CouplingLaw(load_controller_config().replace(law_identify_window=0.0))  # off: nothing is kept
    for stamp, positions, cc in stream[:2000]:
        off.observe_plant(stamp, positions, cc)
    assert off.lever() == configured and off.identifier.weight == 0.0


def test_an_implausible_identified_lever_is_not_used(stream):
    config = load_controller_config().replace(law_identify_window=2.0, law_identify_min_time=1.0,
                                              inertia_flywheel_polar=0.02)  # configured Jp/c_g a quarter of it
    law = CouplingLaw(config)
    for stamp, positions, cc in stream:
        law.observe_plant(stamp, positions, cc)
    assert law.identifier.estimate()[0] == pytest.approx(JP, rel=0.02)
    assert law.lever() == config.inertia_flywheel_polar / config.generator_cg


def test_non_finite_angles_give_no_row():
    config = load_controller_config().replace(law_identify_window=2.0)
    law = CouplingLaw(config)
    for k in range(2000):
        law.observe_plant(k / 200.0, (float("nan"), 0.0, 0.1 * k, 0.35 * k, 0.34 * k), 0.01)
    assert law.identifier.weight == 0.0 and law.identifier.estimate() is None


def noisy(samples, sigma: float, seed: int = 1):
    """``samples`` with Gaussian noise of ``sigma`` [rad] on every angle before the quantum, as a noisier
    encoder reads them."""
    rng = random.Random(seed)
    return [(stamp, tuple(wrapped(quantised(a + rng.gauss(0.0, sigma))) for a in positions), cc)
            for stamp, positions, cc in samples]


def test_encoder_noise_biases_jp_low_with_short_differences_and_a_longer_span_takes_it_out(stream):
    """Noise on the rates (the regressor of Jp) attenuates its least-squares coefficient; c_g's regressor is
    an angle, which the noise barely touches."""
    rough = noisy(stream, 0.01)
    short, _ = identified(rough).estimate()
    ident = PlantIdentifier(2.0, 120.0, span=8)
    for stamp, positions, cc in rough:
        ident.observe(stamp, positions, cc)
    wide, cg = ident.estimate()
    assert short < JP * 0.95, short  # the default span: biased low
    assert abs(wide / JP - 1) < 0.25 * abs(short / JP - 1), (wide, short)
    assert cg == pytest.approx(CG, rel=0.03)
    # without the noise the longer span finds what the short one does
    clean = PlantIdentifier(2.0, 120.0, span=8)
    for stamp, positions, cc in stream:
        clean.observe(stamp, positions, cc)
    assert clean.estimate()[0] == pytest.approx(JP, rel=0.02)


def test_the_law_takes_a_new_rate_span_at_run_time_and_restarts_the_stream(stream):
    config = load_controller_config().replace(law_identify_window=2.0)
    law = CouplingLaw(config)
    assert law.identifier.span == config.law_identify_rate_span
    for stamp, positions, cc in stream[:1000]:
        law.observe_plant(stamp, positions, cc)
    assert law.identifier.samples and law.identifier.start is not None
    law.config = config.replace(law_identify_rate_span=6)
    stamp, positions, cc = stream[1000]
    law.observe_plant(stamp, positions, cc)
    assert law.identifier.span == 6
    assert len(law.identifier.samples) == 1 and law.identifier.start is None  # the samples in flight are gone
    for stamp, positions, cc in stream[1001:]:
        law.observe_plant(stamp, positions, cc)
    assert law.identifier.estimate()[0] == pytest.approx(JP, rel=0.02)


@pytest.mark.parametrize("span", [1, 2, 3, 8, 12, 20])
def test_the_quartic_slope_is_exact_on_quartics_at_the_samples_own_stamps_and_the_central_difference_on_lines(span):
    rng = np.random.default_rng(span)
    uniform = 0.005 * np.arange(-span, span + 1)
    late = uniform + rng.uniform(-0.001, 0.001, uniform.size)  # jitter, and a sample dropped from the row
    late[span] = 0.0
    dropped = np.delete(0.005 * np.arange(-span, span + 2), span + 1 if span > 1 else span + 2)
    dropped -= dropped[span]
    for offsets in (uniform, late, dropped):
        quartic = slope_weights(offsets, "quartic")
        for power in range(min(4, 2 * span) + 1):
            assert float(quartic @ offsets**power) == pytest.approx(1.0 if power == 1 else 0.0, abs=1e-6)
    central = slope_weights(uniform, "central")
    assert central[0] == -central[-1] == pytest.approx(-1.0 / (2 * span * 0.005)) and not central[1:-1].any()
    if span == 1:
        np.testing.assert_allclose(slope_weights(uniform, "quartic"), central, atol=1e-9)  # the difference itself
    # on a sinusoid of ω Δt = 0.02 the central difference over 12 reads 1 % slow, the quartic to 1e-5
    if span == 12:
        x = np.sin(4.0 * uniform + 0.3)
        exact = 4.0 * math.cos(0.3)
        assert float(central @ x) / exact - 1 == pytest.approx(-(span * 0.02) ** 2 / 6, rel=0.01)
        assert abs(float(slope_weights(uniform, "quartic") @ x) / exact - 1) < 1e-5
    # a stack of rows at once (the float's windows' ends)
    stacked = slope_weights(np.vstack([uniform, late]), "quartic")
    np.testing.assert_allclose(stacked, [slope_weights(uniform, "quartic"), slope_weights(late, "quartic")],
                               atol=1e-9)


@pytest.mark.parametrize(("span", "method"), [(0, "central"), (2, "cubic"), (-3, "quartic")])
def test_a_bad_span_or_method_is_refused(span, method):
    with pytest.raises(ValueError, match="must be >= 1"):
        check_rates(span, method)
    with pytest.raises(ValueError, match="must be >= 1"):
        PlantIdentifier(2.0, 120.0, span, method)


def test_a_quartic_slope_over_a_long_span_takes_the_noise_out_of_jp_and_takes_dropped_samples(stream):
    rough = noisy(stream, 0.01)
    short, _ = identified(rough).estimate()
    ident = PlantIdentifier(2.0, 120.0, span=12, method="quartic")
    for stamp, positions, cc in rough:
        ident.observe(stamp, positions, cc)
    jp, cg = ident.estimate()
    assert short < JP * 0.6 and abs(jp / JP - 1) < 0.05, (short, jp)
    assert cg == pytest.approx(CG, rel=0.03)
    # 5 % of the samples dropped: the slopes at the samples' own stamps (the flywheel turns ~0.35 rad a sample)
    rng = random.Random(5)
    holed = PlantIdentifier(2.0, 120.0, span=12, method="quartic")
    for stamp, positions, cc in stream:
        if rng.random() >= 0.05:
            holed.observe(stamp, positions, cc)
    assert holed.estimate()[0] == pytest.approx(JP, rel=0.02)


def test_the_law_takes_a_new_rate_method_at_run_time_and_restarts_the_stream(stream):
    config = load_controller_config().replace(law_identify_window=2.0)
    assert config.law_identify_rate_method == "central"
    law = CouplingLaw(config)
    for stamp, positions, cc in stream[:1000]:
        law.observe_plant(stamp, positions, cc)
    law.config = config.replace(law_identify_rate_method="quartic")
    law.observe_plant(*stream[1000])
    ident = law.identifier
    assert (ident.span, ident.method) == (config.law_identify_rate_span, "quartic")
    assert len(ident.samples) == 1 and ident.start is None  # the samples in flight are gone
    for stamp, positions, cc in stream[1001:]:
        law.observe_plant(stamp, positions, cc)
    assert law.identifier.estimate()[0] == pytest.approx(JP, rel=0.02)


def test_the_law_s_driver_gain_reader_identifies_its_own_flywheel_with_quartic_slopes(stream):
    rough = noisy(stream, 0.01)
    config = load_controller_config().replace(law_identify_window=2.0)
    assert config.law_driver_gain_span == 12  # the configuration's
    off, on = CouplingLaw(config.replace(law_driver_gain_span=0, law_identify_float_fit="inertia")), CouplingLaw(config)
    for k, (stamp, positions, cc) in enumerate(rough):
        off.observe_plant(stamp, positions, cc)
        on.observe_plant(stamp, positions, cc)
        if k == 400:  # 2 s in: not min time of windows behind it
            assert on.reader_flywheel() is None
    assert off.gain_identifier is None and off.reader_flywheel() is None
    assert on.identifier.estimate() == off.identifier.estimate()  # the control's pair untouched
    assert on.identifier.estimate()[0] < 0.6 * JP  # (its span 2 under this noise)
    assert on.reader_flywheel() == pytest.approx(JP, rel=0.05)
    # a sample with no float encoders breaks both streams
    on.observe_plant(rough[-1][0] + 0.005, (math.nan,) * 5, 0.01)
    assert not on.identifier.samples and not on.gain_identifier.samples
