"""The float inertia's online identification (control/identify_float.py) and the predictive mode's use of it."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from gyropto_ros.control.identify import IDENTIFIED_RANGE
from gyropto_ros.control.predict import Planner
from gyropto_ros.jobs import evaluate
from gyropto_ros.model.integrator import Stepper
from gyropto_ros.model.sensors import quantise

SEA = evaluate.Sea(0.45, 1.95, 1)  # a tuning sea
PERIOD = 0.005
WAVE_PERIOD = 0.02
AHEAD = 20.0  # [s] of wave preview


@lru_cache(maxsize=2)
def lighter_float_run(factor: float = 0.8, duration: float = 60.0):
    """A batch run at a fixed c_c of the device with its float's own inertia × ``factor``: (simulated plant,
    spectrum, times, states at the control instants)."""
    plant, _ = evaluate.assemble((("inertia_float_lever", factor),))
    spectrum, excitation = evaluate._excitation(SEA, plant.hydro, duration)
    x0 = plant.seed_state(float(spectrum.peak_frequency))
    rec, _, _ = Stepper(plant.model, PERIOD / 5).run(0.0, x0, duration, 0.01, excitation, record_every=5)
    states = np.vstack([x0[None, :], rec])
    return plant, spectrum, PERIOD * np.arange(len(states)), states


def measured(model, state, noise=None):
    """The encoders' angles of ``state``; ``noise``: (σ [rad], a numpy Generator) added before the quantum."""
    angles = model.joint_positions(state)
    if noise is not None:
        angles = angles + noise[1].normal(0.0, noise[0], len(angles))
    angles = quantise(angles, [4096] * 5)
    return (angles + math.pi) % (2 * math.pi) - math.pi


def fed_planner(identify=(1.0, 120.0, 20.0, "inertia"), every: float = 4.0, until: float | None = None,
                plant=(0.1, 8e-4), noise: float = 0.0, gain_reader=None):
    """A planner of the configured device fed the lighter float's run (encoders, with Gaussian ``noise`` [rad]
    on their angles, and the preview ``AHEAD`` s ahead), asked for a choice's request every ``every`` s:
    (planner, the last request, the simulated J1)."""
    simulated, spectrum, t, states = lighter_float_run()
    configured = evaluate.assemble(())[0].model
    planner = Planner(configured)
    sent, request = 0, None
    rough = (noise, np.random.default_rng(7)) if noise > 0.0 else None
    for k in range(len(t) if until is None else int(until / PERIOD)):
        while sent * WAVE_PERIOD <= t[k] + AHEAD:
            planner.preview.add(sent * WAVE_PERIOD, float(spectrum.elevation(np.array([sent * WAVE_PERIOD]))[0]))
            sent += 1
        planner.observe(t[k], measured(simulated.model, states[k], rough))
        if k % int(every / PERIOD) == 0 and planner.can_choose(t[k], 8.0):
            request = planner.request(t[k], 0.01, 0.01, plant, every, 8.0, 0.3, 0.1, identify_float=identify,
                                      gain_reader=gain_reader)
    return planner, request, simulated.model.device.inertia_float


def test_the_float_s_inertia_is_identified_from_the_encoders_and_the_preview():
    planner, request, simulated = fed_planner()
    configured = planner.model.device.inertia_float
    assert abs(configured - simulated) / simulated > 0.2  # (the case: a float 20 % lighter than configured)
    found = planner.float.estimate()
    assert abs(found - simulated) / simulated < 0.05, (found, simulated)
    # the request's plant carries it, and the model of the choice has that float
    assert request.plant[2] == found or abs(request.plant[2] - found) < 0.5  # (the last request's estimate)
    assert abs(planner.model_for(request.plant).device.inertia_float - request.plant[2]) < 0.01
    assert planner.model_for(request.plant).device.inertia_flywheel_polar == 0.1


def test_the_joint_fit_finds_the_float_and_the_gyroscopic_moment_s_jp_where_a_wrong_jp_misleads_j1_alone():
    planner, _, simulated = fed_planner()
    j1, jp = planner.float.joint()
    assert abs(j1 - simulated) / simulated < 0.03, j1
    assert abs(jp - 0.1) / 0.1 < 0.05, jp  # the simulated device's Jp
    # J1 alone with the Jp a coupling driver 20 % strong gives the flywheel's identification (Jp / 1.2)
    misled, _, _ = fed_planner(plant=(0.1 / 1.2, 8e-4 / 1.2))
    assert abs(misled.float.estimate() - simulated) > 2.0 * abs(j1 - simulated), (misled.float.estimate(), j1)
    np.testing.assert_allclose(misled.float.joint(), (j1, jp), rtol=1e-9)  # the joint fit does not use it


def test_encoder_noise_biases_both_fits_with_short_differences_and_a_longer_span_takes_it_out():
    """σ 1.3 mrad on every angle (about three times the quantum's q/√12): the noisy rates attenuate J1 and,
    through it, push the joint fit's Jp up (a sound driver then reads strong); over 8 samples each side they
    do neither."""
    short, _, simulated = fed_planner(identify=(1.0, 120.0, 20.0, "inertia", 2), noise=1.3e-3)
    wide, _, _ = fed_planner(identify=(1.0, 120.0, 20.0, "inertia", 8), noise=1.3e-3)
    assert short.float.span == 2 and wide.float.span == 8
    assert short.float.estimate() < 0.97 * simulated and short.float.joint()[1] > 0.11, short.float.joint()
    assert abs(wide.float.estimate() / simulated - 1) < 0.02, wide.float.estimate()
    j1, jp = wide.float.joint()
    assert abs(j1 / simulated - 1) < 0.02 and abs(jp / 0.1 - 1) < 0.03, (j1, jp)
    clean, _, _ = fed_planner(identify=(1.0, 120.0, 20.0, "inertia", 8))
    assert abs(clean.float.estimate() / simulated - 1) < 0.02


def test_a_quartic_slope_over_a_long_span_reads_the_float_without_the_long_difference_s_bias():
    """A central difference over 12 samples each side reads the float's rates slow and J1 about 1 % heavy, with
    or without noise; a quartic slope over the same samples neither that nor the short difference's noise."""
    for noise in (0.0, 1.3e-3):
        long, _, simulated = fed_planner(identify=(1.0, 120.0, 20.0, "inertia", 12), noise=noise)
        quartic, _, _ = fed_planner(identify=(1.0, 120.0, 20.0, "inertia", 12, "quartic"), noise=noise)
        assert (quartic.float.span, quartic.float.method) == (12, "quartic")
        assert long.float.estimate() / simulated - 1 > 0.01, long.float.estimate()
        assert abs(quartic.float.estimate() / simulated - 1) < 0.005, quartic.float.estimate()
        j1, jp = quartic.float.joint()
        assert abs(j1 / simulated - 1) < 0.02 and abs(jp / 0.1 - 1) < 0.05, (j1, jp)


def test_the_driver_gain_reader_s_quartic_pair_reads_a_sound_driver_near_1_where_noise_pushes_the_control_s_up():
    """With 1.3 mrad on the angles the control's pair (span 2) reads a sound driver 15 % strong or more; the
    reader's float identification (the joint fit, quartic slopes over 12 samples) over its own flywheel Jp (the
    simulated 0.1 here) reads it within 5 %, and the model of a "joint_driver" choice takes the reader's."""
    control, _, _ = fed_planner(identify=(1.0, 120.0, 20.0, "joint_driver"), noise=1.3e-3)
    read, request, _ = fed_planner(identify=(1.0, 120.0, 20.0, "joint_driver"), noise=1.3e-3, gain_reader=(12, 0.1))
    assert control.driver_gain > 1.15 and control.gain_float is None, control.driver_gain
    assert abs(read.driver_gain - 1.0) < 0.05, read.driver_gain
    assert read.float.joint() == control.float.joint()  # the control's identification untouched
    assert request.plant[3] == read.driver_gain
    # without the reader's flywheel Jp (its min time not behind it) there is no estimate
    unread, _, _ = fed_planner(noise=1.3e-3, gain_reader=(12, None))
    assert math.isnan(unread.driver_gain) and unread.gain_float.weight > 20.0


def test_the_reader_s_fit_gives_the_model_the_reader_s_joint_j1_and_no_driver_gain():
    """With 1.3 mrad on the angles J1 alone over the control's span-2 differences reads the lighter float over
    3 % light; the reader's joint fit (quartic slopes over 12 samples) within 2 %, and a "reader" choice's model
    takes that J1 with a driver's gain of 1. Without the reader the fit is refused."""
    read, request, simulated = fed_planner(identify=(1.0, 120.0, 20.0, "reader"), noise=1.3e-3, gain_reader=(12, 0.1))
    assert read.float.estimate() < 0.97 * simulated, read.float.estimate()
    j1 = read.gain_float.inertia_and_flywheel(20.0)[0]
    assert abs(j1 / simulated - 1) < 0.02, j1
    assert request.plant[2] == j1 and request.plant[3] == 1.0
    assert abs(read.driver_gain - 1.0) < 0.05  # still the diagnostic
    with pytest.raises(ValueError, match='"reader" needs the driver-gain reader'):
        fed_planner(identify=(1.0, 120.0, 20.0, "reader"), until=30.0)


def test_the_reader_driver_fit_gives_the_model_the_reader_s_joint_j1_and_its_driver_gain():
    """"reader_driver": the model takes the reader's joint J1 and the driver's gain of the same fit (here its
    float's Jp over a reader's flywheel Jp 1.25 × too light, a strong driver's reading); refused without the
    reader."""
    read, request, simulated = fed_planner(identify=(1.0, 120.0, 20.0, "reader_driver"), noise=1.3e-3,
                                           gain_reader=(12, 0.1 / 1.25))
    j1, gyroscopic = read.gain_float.inertia_and_flywheel(20.0)
    assert abs(j1 / simulated - 1) < 0.02, j1
    assert abs(read.driver_gain - 1.25) < 0.07 and read.driver_gain == gyroscopic / (0.1 / 1.25)
    assert request.plant[2] == j1 and request.plant[3] == read.driver_gain
    reader, reader_request, _ = fed_planner(identify=(1.0, 120.0, 20.0, "reader"), noise=1.3e-3,
                                            gain_reader=(12, 0.1 / 1.25))
    assert reader_request.plant[2] == request.plant[2] and reader_request.plant[3] == 1.0  # J1 alike, no gain
    with pytest.raises(ValueError, match='"reader_driver" needs the driver-gain reader'):
        fed_planner(identify=(1.0, 120.0, 20.0, "reader_driver"), until=30.0)


def test_a_new_rate_span_starts_the_next_window_afresh_and_keeps_the_rows():
    planner, _, _ = fed_planner(until=30.0)
    ident = planner.float
    rows, weight = ident.xx, ident.weight
    assert ident.span == 2 and ident.start is not None and weight > 0
    ident.configure(1.0, 120.0, 2)
    assert ident.start is not None  # the same span: nothing changes
    ident.configure(1.0, 120.0, 6)
    assert ident.span == 6 and ident.start is None and (ident.xx, ident.weight) == (rows, weight)
    ident.start = 0
    ident.configure(1.0, 120.0, 6, "quartic")  # a new method alike
    assert ident.method == "quartic" and ident.start is None and (ident.xx, ident.weight) == (rows, weight)
    with pytest.raises(ValueError):
        ident.configure(1.0, 120.0, 6, "cubic")
    assert (ident.span, ident.method) == (6, "quartic")  # a bad one changes nothing


def test_joint_driver_takes_the_ratio_of_the_two_jp_as_the_driver_s_gain_and_joint_does_not():
    """The law's (Jp, c_g) as a coupling driver 20 % strong makes the flywheel's identification give them:
    both / 1.2."""
    law_plant = (0.1 / 1.2, 8e-4 / 1.2)
    planner, request, simulated = fed_planner(identify=(1.0, 120.0, 20.0, "joint_driver"), plant=law_plant)
    j1, jp = planner.float.joint()
    assert request.plant[:2] == law_plant and abs(request.plant[2] - j1) < 0.5
    assert abs(request.plant[3] - 1.2) < 0.06, request.plant
    _, joint, _ = fed_planner(identify=(1.0, 120.0, 20.0, "joint"), plant=law_plant)
    assert joint.plant[3] == 1.0 and abs(joint.plant[2] - j1) < 0.5
    _, alone, _ = fed_planner(identify=(1.0, 120.0, 20.0, "inertia"), plant=law_plant)
    assert alone.plant[3] == 1.0 and abs(alone.plant[2] - simulated) > abs(joint.plant[2] - simulated)
    # a driver gain out of range is not used
    planner, request, _ = fed_planner(identify=(1.0, 120.0, 20.0, "joint_driver"), plant=(0.1 / 2.5, 8e-4 / 2.5))
    assert request.plant[3] == 1.0


def test_the_model_runs_the_driver_s_gain_on_the_law_s_plant_and_on_every_command():
    """A request with the law's (Jp/g, c_g/g) and gain g scores as one with (Jp, c_g), gain 1 and every c_c
    (command, held, candidates, slew) × g: the model's device and its applied c_c are the rig's."""
    import dataclasses

    planner, request, _ = fed_planner(identify=(1.0, 120.0, 20.0, "inertia"))
    assert request.plant[3] == 1.0
    g = 1.2
    scaled = dataclasses.replace(request, plant=(0.1 / g, 8e-4 / g, request.plant[2], g))
    plain = dataclasses.replace(request, command=g * request.command, held=g * request.held,
                                rate_max=g * request.rate_max, candidates=tuple(g * c for c in request.candidates))
    a, b = planner.evaluate(scaled), planner.evaluate(plain)
    np.testing.assert_allclose(a.shares, b.shares, atol=1e-9)
    np.testing.assert_allclose(a.energies, b.energies, rtol=1e-9)
    assert a.coupling_cc == pytest.approx(b.coupling_cc / g)  # the choice is a command
    assert planner.model_for((0.1 / g * g, 8e-4 / g * g, request.plant[2])).device.inertia_flywheel_polar == \
        pytest.approx(0.1)
    unscaled = planner.evaluate(dataclasses.replace(request, plant=(0.1 / g, 8e-4 / g, request.plant[2], 1.0)))
    assert unscaled.energies != a.energies  # (the gain matters)


def test_an_ensemble_scores_each_candidate_by_its_mean_over_three_floats():
    import dataclasses

    planner, request, _ = fed_planner()
    assert request.ensemble == (1.0,)
    j1 = request.plant[2]
    singles = [planner.evaluate(dataclasses.replace(request, plant=request.plant[:2] + (f * j1, 1.0)))
               for f in (0.97, 1.0, 1.03)]
    assert singles[0].energies != singles[2].energies  # (the float matters)
    mean = planner.evaluate(dataclasses.replace(request, ensemble=(0.97, 1.0, 1.03)))
    np.testing.assert_allclose(mean.shares, np.mean([c.shares for c in singles], axis=0), rtol=1e-12)
    np.testing.assert_allclose(mean.energies, np.mean([c.energies for c in singles], axis=0), rtol=1e-12)
    assert mean.plant == request.plant  # the choice reports the model's own J1
    planner, request, _ = fed_planner(until=30.0)
    later = planner.request(30.0, 0.01, 0.01, (0.1, 8e-4), 4.0, 8.0, 0.3, 0.1, identify_float=None, spread=0.03)
    assert later.ensemble == (0.97, 1.0, 1.03)


def test_the_identified_float_is_used_only_after_its_min_time_and_off_is_the_model_s_own():
    configured = evaluate.assemble(())[0].model.device.inertia_float
    _, early, _ = fed_planner(identify=(1.0, 120.0, 1e6, "inertia"))
    assert early.plant[2] == configured  # not yet the min time of windows behind it
    planner, off, _ = fed_planner(identify=(0.0, 120.0, 20.0, "inertia"))
    assert off.plant[2] == configured and planner.float.weight == 0.0
    assert planner.model_for(off.plant) is planner.model_for((0.1, 8e-4))  # the device file's float itself
    planner, _, _ = fed_planner(identify=None)
    assert planner.float.weight == 0.0


def test_an_identified_float_out_of_range_is_not_used():
    planner, _, _ = fed_planner(until=30.0)
    ident = planner.float
    assert ident.weight > 20.0
    for factor, used in ((IDENTIFIED_RANGE[1] * 1.01, False), (IDENTIFIED_RANGE[0] * 0.99, False), (0.9, True)):
        ident.x_given = ident.xx * factor * ident.configured
        assert (ident.inertia(20.0) != ident.configured) is used


def test_a_window_never_spans_a_restart_of_the_observer():
    planner, _, _ = fed_planner(until=30.0)
    ident, observer = planner.float, planner.observer
    simulated, _, t, states = lighter_float_run()
    observer.reset()  # (a fault, a time jump)
    k0 = int(30.0 / PERIOD)
    for k in range(k0, k0 + 20):  # fewer samples than a window
        observer.observe(t[k], measured(simulated.model, states[k]))
    weight = ident.weight
    assert ident.update(observer, planner.preview, planner.filter, 0.1) == 0 and ident.weight == weight
    for k in range(k0 + 20, k0 + 400):
        observer.observe(t[k], measured(simulated.model, states[k]))
    assert ident.update(observer, planner.preview, planner.filter, 0.1) >= 1
    assert ident.start >= 200  # the windows start after the restart: its samples count from 0


def test_the_excitation_integral_takes_a_window_that_starts_and_ends_on_the_preview_s_edges():
    """A window whose first stamp is the first the preview covers, and whose stamp divides by the grid's period to
    just below its index, still finds its samples in the preview; the last one likewise at the far edge."""
    from gyropto_ros.control.identify_float import FloatIdentifier
    from gyropto_ros.control.predict import WavePreview

    excitation = Planner(evaluate.assemble(())[0].model).filter
    dt, spectrum = excitation.sample_period, lighter_float_run()[1]
    below = next(n for n in range(1000, 5000) if (n * dt) / dt < n)  # n·dt / dt just below n
    above = next(n for n in range(below + 100, 9000) if (n * dt) / dt > n)
    preview = WavePreview(dt)
    for n in range(below - excitation.n_history, above + excitation.n_preview + 1):  # covers below … above exactly
        assert preview.add(n * dt, float(spectrum.elevation(np.array([n * dt]))[0]))
    for first, last in ((below * dt, below * dt + 1.0), (above * dt - 1.0, above * dt)):
        m = FloatIdentifier._excitation_integrals(preview, excitation, np.array([first, last]))
        assert m.shape == (2, 1) and np.all(np.isfinite(m)) and np.all(m != 0.0)


def test_an_identification_that_raises_leaves_the_choice_and_is_counted(monkeypatch):
    from gyropto_ros.control.identify_float import FloatIdentifier

    planner, _, _ = fed_planner(until=30.0)
    found = planner.float.inertia(20.0)

    def broken(self, *args):
        raise FloatingPointError("a row of NaNs")

    monkeypatch.setattr(FloatIdentifier, "update", broken)
    simulated, spectrum, t, states = lighter_float_run()
    k = int(30.0 / PERIOD)
    planner.observe(t[k], measured(simulated.model, states[k]))
    request = planner.request(t[k], 0.01, 0.01, (0.1, 8e-4), 4.0, 8.0, 0.3, 0.1,
                              identify_float=(1.0, 120.0, 20.0, "inertia"))
    assert request is not None and request.plant[2] == found  # the rows before stand
    assert planner.float_failures == 1 and "FloatingPointError: a row of NaNs" in planner.last_float_failure
    assert planner.float.start is None
