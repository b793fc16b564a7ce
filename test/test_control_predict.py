"""The law's predictive mode (control/predict.py): the state observer, the wave preview, the planner's
prediction and choice, and the Controller's use of it (degrading to the law without a preview)."""

from __future__ import annotations

import math
from functools import lru_cache
from types import SimpleNamespace

import numpy as np
import pytest

from gyropto_ros import levels
from gyropto_ros.control import Controller, load_controller_config
from gyropto_ros.control.predict import (
    CANDIDATES,
    LOG,
    SLEW_STEP,
    SPAN,
    Planner,
    StateObserver,
    WavePreview,
    band_share,
    net_energy,
    slew_schedule,
)
from gyropto_ros.jobs import evaluate
from gyropto_ros.model.integrator import Stepper
from gyropto_ros.model.sensors import quantise

SEA = evaluate.Sea(0.45, 1.95, 1)  # a tuning sea
PERIOD = 0.005


@lru_cache(maxsize=1)
def run(duration: float = 30.0, cc: float = 0.01):
    """A batch run at a fixed c_c: (plant, spectrum, times, states at the control instants)."""
    plant, sim = evaluate.assemble(())
    spectrum, excitation = evaluate._excitation(SEA, plant.hydro, duration)
    model = plant.model
    stepper = Stepper(model, PERIOD / 5)
    x0 = plant.seed_state(float(spectrum.peak_frequency))
    rec, _, _ = stepper.run(0.0, x0, duration, cc, excitation, record_every=5)
    states = np.vstack([x0[None, :], rec])
    return plant, spectrum, PERIOD * np.arange(len(states)), states


def measured(model, state):
    """The encoder angles (contract order, 4096 counts/rev, wrapped) of one state."""
    angles = quantise(model.joint_positions(state), [4096] * 5)
    return (angles + math.pi) % (2 * math.pi) - math.pi


def test_the_observer_finds_the_whole_state_from_quantised_wrapped_angles():
    plant, _, t, states = run()
    observer = StateObserver(plant.model)
    errors = []
    for k in range(len(t)):
        observer.observe(t[k], measured(plant.model, states[k]))
        if k in (2000, 3000, 4000, 5000, 6000):
            errors.append(observer.state() - states[k])
    e = np.abs(np.array(errors))
    # angles: to a few quanta, ψ and ϑ unwrapped continuously (no turn lost while they turned many times); their
    # offset is a whole number of turns, the wrap of the first sample (the model uses sin ψ, cos ψ and ϑ̇ only)
    turns = e[:, 2:4] / (2 * math.pi)
    assert np.max(e[:, :2]) < 5e-3 and np.max(np.abs(turns - np.round(turns))) * 2 * math.pi < 5e-3
    assert np.ptp(np.round(turns), axis=0).max() == 0
    assert np.max(e[:, 4:8]) < 0.06  # rates [rad/s] (the cubic fit of 200 ms of quantised angles: RMS ≈ 0.015)
    radiation = np.abs(states[[2000, 3000, 4000, 5000, 6000]][:, 8:])
    assert np.max(e[:, 8:]) < 0.1 * np.max(radiation)  # integrated from the estimated float rates


def test_the_observer_restarts_its_fit_after_a_gap_and_on_a_non_finite_angle():
    plant, _, t, states = run()
    observer = StateObserver(plant.model)
    for k in range(SPAN):
        observer.observe(t[k], measured(plant.model, states[k]))
    assert observer.ready
    observer.observe(t[SPAN] + 0.5, measured(plant.model, states[SPAN]))  # 0.5 s gap
    assert not observer.ready
    for k in range(SPAN + 1, 2 * SPAN):
        observer.observe(t[k] + 0.5, measured(plant.model, states[k]))
    assert observer.ready
    observer.observe(t[2 * SPAN] + 0.5, [float("nan")] * 5)
    assert not observer.ready and not np.any(observer.radiation_state)


def test_the_observer_folds_its_log_in_whenever_it_fills_and_gives_the_same_state_and_ring_history():
    """Samples are only logged per measurement and folded in when asked (or when the log is full): asked often
    or only at the end of a run longer than the log, the state and the ring-speed history are the same."""
    plant, _, t, states = run()
    often, once = StateObserver(plant.model), StateObserver(plant.model)
    end = LOG + 500
    for k in range(end):
        z = measured(plant.model, states[k % len(t)])
        stamp = PERIOD * k
        often.observe(stamp, z)
        once.observe(stamp, z)
        if k % 997 == 0 and often.ready:
            often.state()
    assert np.array_equal(often.state(), once.state())
    since = PERIOD * (end - 1) - 10.0
    (t_often, v_often), (t_once, v_once) = often.ring_history(since), once.ring_history(since)
    assert np.array_equal(t_often, t_once) and np.array_equal(v_often, v_once)
    assert len(t_once) == 2000 and t_once[0] > since  # the last 10 s, every sample
    k = np.arange(end - 2000, end)  # the mean ring speed over each interval: the true one to a few quanta / 5 ms
    truth = 0.5 * (states[k % len(t), 6] + states[(k - 1) % len(t), 6])
    inside = (k % len(t)) != 0  # (the run's states start again there: a step of the angles, not an interval)
    assert np.max(np.abs(v_once - truth)[inside]) < 0.5


def test_the_wave_preview_keeps_a_gap_free_grid_and_refuses_bad_samples():
    w = WavePreview(0.02)
    assert not w.add(0.013, 0.1) and not w.add(0.02, float("nan")) and not w.add(float("inf"), 0.0)
    assert w.rejected == 3
    for i in range(100):
        assert w.add(0.02 * i, math.sin(i))
    assert w.add(0.02 * 50, 9.0)  # a republished sample: already held, unchanged
    assert w.covers(0.0, 1.98) and not w.covers(0.0, 2.0) and not w.covers(-0.02, 1.0)
    stamps, eta = w.samples(0.5, 1.0)
    assert np.allclose(stamps, 0.02 * np.arange(25, 51)) and np.allclose(eta, np.sin(np.arange(25, 51)))
    w.add(0.02 * 150, 1.0)  # a gap: the buffer restarts from this sample
    assert not w.covers(0.0, 1.0) and w.covers(3.0, 3.0)
    for i in range(151, 151 + int(250 / 0.02)):  # more than the memory: the oldest go
        w.add(0.02 * i, 0.0)
    assert len(w.eta) == int(200 / 0.02) and not w.covers(3.0, 3.0)
    assert w.add(0.0, 0.5) and w.covers(0.0, 0.0) and len(w.eta) == 1  # a step back: a new stream


def test_the_preview_peak_frequency_finds_a_harmonic_sea():
    w = WavePreview(0.02)
    assert math.isnan(w.peak_frequency())
    for i in range(int(100 / 0.02)):
        w.add(0.02 * i, 0.3 * math.cos(2.7 * 0.02 * i))
    assert w.peak_frequency() == pytest.approx(2.7, rel=0.03)


def planner_with_truth(horizon: float = 8.0):
    """A planner fed the true run's angles up to 20 s and the sea's elevation to 20 s + horizon + 2 s."""
    plant, spectrum, t, states = run()
    planner = Planner(plant.model)
    k_now = int(round(20.0 / PERIOD))
    for k in range(k_now + 1):
        planner.observe(t[k], measured(plant.model, states[k]))
    for i in range(int((20.0 + horizon + 2.5) / 0.02)):
        planner.preview.add(0.02 * i, float(spectrum.elevation(0.02 * i)))
    return plant, spectrum, planner, t[k_now], states[k_now]


def test_the_planner_predicts_what_the_device_does_from_its_estimate():
    plant, spectrum, planner, now, x_true = planner_with_truth()
    device = plant.device
    plan = (device.inertia_flywheel_polar, device.generator_cg)
    omega0 = float(spectrum.peak_frequency)
    choice = planner.choose(now, 0.01, plan, 4.0, 8.0, 1.0, 1.0e9, omega0, candidates=(0.01, 0.03))
    # the same candidates simulated from the true state on the true excitation
    _, excitation = evaluate._excitation(SEA, plant.hydro, 40.0)
    stepper = Stepper(plant.model, PERIOD / 5)
    truth = []
    for cc in (0.01, 0.03):
        rec, _, _ = stepper.run(now, x_true, 8.0, cc, excitation, record_every=5)
        s = np.vstack([x_true[None, :], rec])
        p = plant.model.generator_power(s)
        energy = float(np.sum(0.5 * (p[1:] + p[:-1])) * PERIOD)
        energy += float(plant.model.spin_energy(s[-1:])[0] - plant.model.spin_energy(s[:1])[0])
        truth.append(energy)
    assert choice.energies == pytest.approx(truth, rel=0.05)
    assert choice.energies[0] != pytest.approx(choice.energies[1], rel=0.05)  # the candidates differ
    assert choice.coupling_cc == (0.01, 0.03)[int(np.argmax(choice.energies))]  # slack 1: energy alone


def test_the_compiled_scores_are_the_advance_band_share_and_net_energy_of_each_candidate_schedule():
    """One compiled call scores every candidate; here each is done again with the integrator's own advance, the
    slew schedule and the module's ``band_share`` and ``net_energy`` (a delay and a held target that differ from
    the command, so that both phases of the schedule are there)."""
    plant, spectrum, planner, now, _ = planner_with_truth()
    plan = (plant.device.inertia_flywheel_polar, plant.device.generator_cg)
    omega0, candidates = float(spectrum.peak_frequency), (0.005, 0.02, 0.1)
    request = planner.request(now, 0.012, 0.03, plan, 4.0, 8.0, 0.05, 0.1, 0.5, omega0, candidates)
    choice = planner.evaluate(request)
    history_t, history_v = request.history
    periods, n_sub = int(round(8.0 / PERIOD)), 5
    stepper = Stepper(plant.model, PERIOD / n_sub)
    m1, m3 = planner.filter.table(*request.elevation).moments(stepper.stage_times(now, 8.0))
    moments = SimpleNamespace(moments=lambda t: (m1, m3))
    times = np.concatenate([history_t, now + PERIOD * np.arange(1, periods + 1)])
    for cc, share, energy in zip(candidates, choice.shares, choice.energies, strict=True):
        values = slew_schedule(0.012, 0.03, cc, periods, 100, 20, 0.1 * SLEW_STEP)
        assert values[0] == pytest.approx(0.022) and values[99] == 0.03 and values[-1] == cc
        rec, _, _ = stepper.run(now, request.state, 8.0, np.repeat(values, n_sub), moments, record_every=n_sub)
        states = np.vstack([request.state[None, :], rec])
        ring = np.concatenate([history_v, plant.model.joint_velocities(states[1:])[:, 2]])
        assert share == band_share(times, ring, omega0, len(history_v))
        assert energy == pytest.approx(net_energy(plant.model, states, PERIOD), rel=1e-9)
    assert len(set(choice.energies)) == 3 and 0.0 < max(choice.shares)


def test_the_compiled_energy_follows_the_generator_on_the_spin_shaft_too():
    """With the generator on the spin shaft its power is c_g (N ψ̇)², not c_g ϑ̇²: the compiled score's energy is
    ``net_energy`` of that model's run (2 s, one candidate held from the start)."""
    from gyropto_ros.control.predict import score_candidates
    from gyropto_ros.model.dynamics import GyroptoModel

    plant, spectrum, planner, now, x_true = planner_with_truth()
    model = GyroptoModel(plant.device, plant.hydro, dof=4, generator_location="spin_shaft")
    periods, n_sub = int(round(2.0 / PERIOD)), 5
    stepper = Stepper(model, PERIOD / n_sub)
    elevation = planner.preview.samples(*planner.needs(now, 2.0))
    m1, m3 = planner.filter.table(*elevation).moments(stepper.stage_times(now, 2.0))
    history = (now - PERIOD * np.arange(5, 0, -1), np.full(5, float(x_true[6])))
    shares, energies = score_candidates(model, planner.filter, elevation, now, x_true, PERIOD, n_sub, periods, 0.02,
                                        0.02, (0.02,), 0, 20, 1.0, history, float(spectrum.peak_frequency))
    rec, _, _ = stepper.run(now, x_true, 2.0, 0.02, SimpleNamespace(moments=lambda t: (m1, m3)), record_every=n_sub)
    states = np.vstack([x_true[None, :], rec])
    assert energies[0] == pytest.approx(net_energy(model, states, PERIOD), rel=1e-9)
    assert energies[0] != pytest.approx(net_energy(plant.model, states, PERIOD), rel=1e-3)  # the other generator


def test_a_choice_evaluated_on_a_thread_does_not_stop_the_calling_thread_for_its_advances():
    """The candidates' advances (a few tens of ms here) release the GIL: while a choice is evaluated on a worker
    thread, the thread that takes the measurements is never stopped for long (with the GIL held through the
    advances it would stop for all of them at once). Best of three, for a VM that stalls now and then."""
    import threading
    import time

    plant, spectrum, planner, now, _ = planner_with_truth()
    plan = (plant.device.inertia_flywheel_polar, plant.device.generator_cg)
    request = planner.request(now, 0.01, 0.01, plan, 4.0, 8.0, 0.05, 0.05, 0.0, float(spectrum.peak_frequency))
    planner.evaluate(request)  # compiled
    started = time.perf_counter()
    planner.evaluate(request)  # alone, this long
    alone = time.perf_counter() - started
    longest = []
    for _ in range(3):
        worker = threading.Thread(target=planner.evaluate, args=(request,))
        stop, last = 0.0, time.perf_counter()
        worker.start()
        while worker.is_alive():
            now_ = time.perf_counter()
            stop, last = max(stop, now_ - last), now_
        worker.join()
        longest.append(stop)
        if stop < 0.25 * alone:
            break
    assert min(longest) < 0.25 * alone, (longest, alone)


def test_the_planner_holds_the_band_first_and_then_takes_the_energy():
    plant, spectrum, planner, now, _ = planner_with_truth()
    plan = (plant.device.inertia_flywheel_polar, plant.device.generator_cg)
    choice = planner.choose(now, 0.01, plan, 4.0, 8.0, 0.05, 0.05, float(spectrum.peak_frequency))
    shares, energies = np.array(choice.shares), np.array(choice.energies)
    allowed = shares >= shares.max() - 0.05
    assert choice.coupling_cc == CANDIDATES[int(np.flatnonzero(allowed)[np.argmax(energies[allowed])])]
    assert planner.next_choice == pytest.approx(now + 4.0) and not planner.due(now + 3.9) and planner.due(now + 4.0)


def test_the_planner_makes_no_choice_without_a_preview_that_covers_the_horizon():
    plant, spectrum, planner, now, _ = planner_with_truth(horizon=8.0)
    plan = (plant.device.inertia_flywheel_polar, plant.device.generator_cg)
    assert planner.choose(now, 0.01, plan, 4.0, 12.0, 0.05, 0.05, float(spectrum.peak_frequency)) is None
    assert planner.choice is None
    # and with ω0 to be found from the preview, too short a record gives none either
    assert planner.choose(now, 0.01, plan, 4.0, 8.0, 0.05, 0.05, 0.0) is None


def plan_config(delay: float = 0.0):
    """The configuration of the Controller tests: a choice every 4 s, 8 s ahead, the sea's ω0 given."""
    return load_controller_config().replace(law_plan_every=4.0, law_plan_horizon=8.0, law_plan_delay=delay,
                                            law_plan_peak_frequency=float(run()[1].peak_frequency))


def feed_preview(core, sent: int, until: float) -> int:
    """The run's sea elevation on the 50 Hz grid from sample ``sent`` to ``until`` [s]; the next sample's index."""
    spectrum = run()[1]
    while sent * 0.02 <= until:
        core.on_wave_sample(sent * 0.02, float(spectrum.elevation(sent * 0.02)))
        sent += 1
    return sent


def slow_evaluation(monkeypatch, seconds: float) -> None:
    """Every choice's evaluation takes ``seconds`` more of wall time."""
    import time

    fast = Planner.evaluate

    def evaluate_slowly(self, request):
        time.sleep(seconds)
        return fast(self, request)

    monkeypatch.setattr(Planner, "evaluate", evaluate_slowly)


def controller_commands(plan_model, wave: bool, duration: float = 30.0, delay: float = 0.0, executor=None,
                        wait: bool = True):
    """The Controller's commands over the run's angles (the run's own c_c applied throughout)."""
    plant, spectrum, t, states = run()
    core = Controller(plan_config(delay), plan_model=plan_model, plan_executor=executor, plan_wait=wait)
    out, sent = [], 0
    for k in range(int(duration / PERIOD)):
        if wave:
            sent = feed_preview(core, sent, t[k] + 12.0)
        out.append(core.on_measurement(t[k], measured(plant.model, states[k]), 0.01).coupling_cc)
    return core, np.array(out)


def test_the_controller_gives_the_planner_its_float_fit_rates_and_ensemble_from_the_configuration(monkeypatch):
    from gyropto_ros.control.predict import Planner

    seen = []
    request = Planner.request

    def recorded(self, *args, **kwargs):
        r = request(self, *args, **kwargs)
        seen.append((kwargs["identify_float"], kwargs["spread"], None if r is None else r.ensemble))
        return r

    monkeypatch.setattr(Planner, "request", recorded)
    plant, _, t, states = run()
    core = Controller(plan_config().replace(law_identify_float_fit="joint_driver", law_plan_ensemble_spread=0.02,
                                            law_identify_rate_span=5, law_identify_rate_method="quartic"),
                      plan_model=plant.model)
    sent = 0
    for k in range(int(10.0 / PERIOD)):
        sent = feed_preview(core, sent, t[k] + 12.0)
        core.on_measurement(t[k], measured(plant.model, states[k]), 0.01)
    made = [s for s in seen if s[2] is not None]
    assert made and all(s[0][3:] == ("joint_driver", 5, "quartic") and s[1] == 0.02 for s in seen)
    assert made[-1][2] == (0.98, 1.0, 1.02)
    assert (core.planner.float.span, core.planner.float.method) == (5, "quartic")


@pytest.mark.parametrize("warned_fit, span, min_time, odd_gain", [("joint_driver_warned", 0, 20.0, 1.3),
                                                                   ("reader_driver_warned", 12, 5.0, 1.3),
                                                                   ("reader_driver_warned", 12, 5.0, 0.7),
                                                                   ("reader_driver_strong", 12, 5.0, 1.3),
                                                                   ("reader_driver_strong", 12, 5.0, 0.7)])
def test_a_driver_warned_fit_fits_j1_alone_until_the_driver_gain_warning_holds(monkeypatch, warned_fit, span,
                                                                                min_time, odd_gain):
    """``joint_driver_warned`` (the control's pair reads the gain) and ``reader_driver_warned`` (the reader does):
    each choice's model takes the driver's gain only while the warning holds, which the estimate of the choice
    before set, and otherwise J1 alone. ``reader_driver_strong`` takes it only while the warning holds for a gain
    read above 1: a reading of 1.3 between 10 and 20 s switches it, one of 0.7 there does not (``odd_gain`` is
    the gain read then, 1.0 elsewhere)."""
    from gyropto_ros.control.identify_float import FloatIdentifier

    seen, reading = [], {"gain": 1.0}
    request = Planner.request

    def recorded(self, stamp, *args, **kwargs):
        r = request(self, stamp, *args, **kwargs)
        if r is not None:
            seen.append((kwargs["identify_float"][3], reading["gain"], r.plant[3]))
        return r

    def identified(self, min_time):  # the float's fit reads a flywheel reading["gain"] × the device file's
        return self.configured, reading["gain"] * self.configured_flywheel

    monkeypatch.setattr(Planner, "request", recorded)
    monkeypatch.setattr(FloatIdentifier, "inertia_and_flywheel", identified)
    plant, _, t, states = run()
    core = Controller(plan_config().replace(law_identify_float_fit=warned_fit, law_driver_gain_tolerance=0.15,
                                            law_driver_gain_span=span, law_identify_min_time=min_time),
                      plan_model=plant.model)  # (the float's fits read the gain as patched; the reader's
    #                                             flywheel Jp, identified, is there from min_time on)
    warned = warned_fit.removesuffix("_warned").removesuffix("_strong")
    switches = odd_gain > 1.0 or warned_fit.endswith("_warned")
    sent = 0
    for k in range(len(t)):
        reading["gain"] = odd_gain if 10.0 <= t[k] < 20.0 else 1.0
        sent = feed_preview(core, sent, t[k] + 12.0)
        core.on_measurement(t[k], measured(plant.model, states[k]), 0.01)
    fits = [fit for fit, _, _ in seen]
    assert sum(before == odd_gain for _, before, _ in seen[:-1]) > 1  # choices followed the odd reading
    if switches:
        assert warned in fits and fits.index(warned) > 1 and fits[-1] == "inertia"
    else:
        assert set(fits) == {"inertia"}
    for (fit, gain, in_model), (_, before, _) in zip(seen[1:], seen, strict=False):
        assert fit == (warned if switches and before == odd_gain else "inertia")
        if fit == "inertia":
            assert in_model == 1.0
        else:  # the ratio to the law's Jp, the device file's to a few per cent here
            assert in_model == pytest.approx(gain, rel=0.05)
    assert seen[0][0] == "inertia"


def test_the_driver_gain_reader_reads_the_gain_by_its_own_pair_and_leaves_every_command_as_it_was():
    plant, _, t, states = run()

    def commands(span):  # J1 alone in the model with and without the reader (the default takes its gain when warned)
        core = Controller(plan_config().replace(law_driver_gain_span=span, law_identify_min_time=5.0,
                                                law_identify_float_fit="inertia"), plan_model=plant.model)
        out, gains, sent = [], [], 0
        for k in range(len(t)):
            sent = feed_preview(core, sent, t[k] + 12.0)
            out.append(core.on_measurement(t[k], measured(plant.model, states[k]), 0.01).coupling_cc)
            gains.append(core.law.state.terms.get("plan_driver_gain_estimate", math.nan))
        return core, np.array(out), np.array(gains)

    off, off_commands, off_gains = commands(0)
    on, on_commands, on_gains = commands(12)
    assert np.array_equal(off_commands, on_commands)  # the control's identifications are untouched
    assert off.law.gain_identifier is None and off.planner.gain_float is None
    assert (on.law.gain_identifier.span, on.law.gain_identifier.method) == (12, "quartic")
    assert (on.planner.gain_float.span, on.planner.gain_float.method) == (12, "quartic")
    assert on.planner.gain_float.weight == off.planner.float.weight > 5.0  # the same windows, other rates
    read = on_gains[np.isfinite(on_gains)]
    assert read.size and abs(read[-1] - 1.0) < 0.05, read  # a sound driver, after 5 s of windows at first
    assert not np.array_equal(read, off_gains[np.isfinite(off_gains)][-read.size:])  # its own estimate
    expected = on.planner.gain_float.inertia_and_flywheel(5.0)[1] / on.law.reader_flywheel()
    assert on_gains[-1] == pytest.approx(expected, rel=0.02)  # (the last request's, a few samples before)
    # set to 0 at run time: the reader's rows are gone with the next sample
    on.reconfigure(on.config.replace(law_driver_gain_span=0))
    on.law.observe_plant(t[-1] + PERIOD, measured(plant.model, states[-1]), 0.01)
    assert on.law.gain_identifier is None


def test_without_the_wave_preview_the_predictive_mode_is_the_law_exactly():
    plant = run()[0]
    _, law = controller_commands(None, wave=False)
    core, predictive = controller_commands(plant.model, wave=False)
    assert np.array_equal(law, predictive)
    assert math.isnan(core.law.state.terms["plan"])


def test_with_the_preview_the_controller_commands_the_choices_within_its_limits():
    plant = run()[0]
    _, law = controller_commands(None, wave=True)
    core, predictive = controller_commands(plant.model, wave=True)
    assert not np.array_equal(law, predictive)
    choice = core.planner.choice
    assert choice is not None and core.law.state.terms["plan"] == choice.coupling_cc
    # the float's identification runs with the choices (the configuration's), and the diagnostics say its J1
    assert core.config.law_identify_float_window > 0.0 and core.planner.float.weight > 10.0
    assert core.law.state.terms["plan_float_inertia"] == choice.plant[2]
    # the configuration's fit is J1 alone while the driver reads sound: the model runs the driver as told; the two
    # Jp's ratio is reported
    assert core.config.law_identify_float_fit == "reader_driver_strong" and not core.driver_gain_warned
    assert core.law.state.terms["plan_driver_gain"] == choice.plant[3] == 1.0
    assert core.law.state.terms["plan_driver_gain_estimate"] is core.planner.driver_gain
    config = core.config
    assert np.all(np.abs(np.diff(predictive)) <= config.coupling_cc_rate_max * config.watchdog_timeout + 1e-12)
    assert np.all((predictive >= config.coupling_cc_min) & (predictive <= config.coupling_cc_max))
    # a time jump forgets the state estimate and the choice; the law's command stands until the next choice
    plant_, spectrum, t, states = run()
    core.on_measurement(t[-1] + 5.0, measured(plant.model, states[-1]), 0.01)
    assert core.planner.choice is None and not core.planner.observer.ready


def test_a_driver_gain_estimate_off_1_by_more_than_the_tolerance_warns_while_tracking():
    plant, _, t, states = run()
    core, _ = controller_commands(plant.model, wave=True, duration=29.0)
    assert core.config.law_driver_gain_tolerance == 0.15  # the configuration's (a placeholder)
    tolerance = 0.15
    core.reconfigure(core.config.replace(law_driver_gain_tolerance=tolerance))

    def diagnostics_with(gain, k):
        core.planner.driver_gain = gain
        core.on_measurement(t[k], measured(plant.model, states[k]), 0.01)
        level, message, values = core.diagnostics()
        assert values["mode"] == "tracking"
        assert values["law_plan_driver_gain_estimate"] == gain or math.isnan(gain)
        return level, message

    k = int(29.0 / PERIOD)  # the measurements after those given
    for gain in (math.nan, 1.0, 1.0 + 0.9 * tolerance, 1.0 - 0.9 * tolerance):
        assert diagnostics_with(gain, k) == (levels.OK, f"tracking: c_c {core.command:.4g} N m s")
        k += 1
    for gain in (1.0 + 1.1 * tolerance, 1.0 - 1.1 * tolerance, 1.25):
        level, message = diagnostics_with(gain, k)
        k += 1
        assert level == levels.WARN and f"the coupling driver's gain reads {gain:.3g}" in message
        assert "warned beyond 1 ± 0.15, cleared within 1 ± 0.12" in message
        assert "check the driver's calibration" in message
    # the deadband: a warning holds until the estimate is back within 0.8 × the tolerance, then a reading inside
    # the tolerance does not set it again
    for gain, warned in ((1.0 + 0.9 * tolerance, True), (1.0 - 0.85 * tolerance, True), (1.0 + 0.75 * tolerance, False),
                         (1.0 + 0.9 * tolerance, False), (1.0 - 1.1 * tolerance, True), (math.nan, False),
                         (1.0 - 0.9 * tolerance, False)):
        assert diagnostics_with(gain, k)[0] == (levels.WARN if warned else levels.OK), gain
        k += 1
    diagnostics_with(1.25, k)
    core.reconfigure(core.config.replace(law_driver_gain_tolerance=0.0))  # 0: never, at once
    assert core.diagnostics()[0] == levels.OK
    assert diagnostics_with(1.25, k + 1)[0] == levels.OK


def test_the_time_a_choice_takes_is_not_counted_as_the_measurements_silence(monkeypatch):
    """A choice holds the measurement call (~0.1 s); on a wall clock the watchdog would then find the last arrival
    older than its timeout at once, and command the safe c_c, though the measurements were only queued."""
    plant = run()[0]
    slow_evaluation(monkeypatch, 0.3)
    core, _ = controller_commands(plant.model, wave=True, duration=21.0)
    _, spectrum, t, states = run()
    for i in range(int(33.0 / 0.02), int(40.0 / 0.02)):  # the preview on (the helper gave it to 33 s)
        core.on_wave_sample(0.02 * i, float(spectrum.elevation(0.02 * i)))
    k = int(round(21.0 / PERIOD))
    while core.planner.choice is None or core.planner.choice.stamp < 21.0:  # on to the next choice
        core.on_measurement(t[k], measured(plant.model, states[k]), 0.01)
        k += 1
    stamp, last = t[k - 1], core.watchdog.last
    assert core.planner.choice.stamp == stamp and last >= stamp + 0.3
    timeout = core.config.watchdog_timeout
    assert core.on_timer(stamp + 0.3 + 0.5 * timeout) is None
    assert core.on_timer(last + timeout) is not None and core.stale


def test_a_choice_takes_effect_its_delay_after_the_measurement_it_is_made_from():
    plant = run()[0]
    _, law = controller_commands(None, wave=True)
    _, at_once = controller_commands(plant.model, wave=True)
    core, delayed = controller_commands(plant.model, wave=True, delay=0.5)
    # the first choice changes the law's command at the measurement it is made from, or 0.5 s (100 periods) later
    first, first_delayed = (int(np.flatnonzero(c != law)[0]) for c in (at_once, delayed))
    assert first_delayed == first + 100
    assert core.planner.choice is not None and core.planner.late == 0


def test_the_prediction_holds_the_target_in_effect_until_the_choice_takes_effect():
    plant, spectrum, planner, now, _ = planner_with_truth()
    plan = (plant.device.inertia_flywheel_polar, plant.device.generator_cg)
    omega0 = float(spectrum.peak_frequency)

    def energies(delay):
        request = planner.request(now, 0.01, 0.01, plan, 4.0, 8.0, 0.05, 0.05, delay, omega0, (0.01, 0.052))
        return planner.evaluate(request).energies

    at_once, delayed = energies(0.0), energies(0.5)
    assert delayed[0] == pytest.approx(at_once[0], rel=1e-9)  # the candidate that is the target held: no change
    assert delayed[1] != pytest.approx(at_once[1], rel=1e-4)  # the other one starts its slew 0.5 s later


def test_on_a_worker_thread_the_commands_are_those_of_the_choices_made_at_once(monkeypatch):
    """With ``plan_wait`` a choice slower than its delay (here 0.2 s of wall time against 0.5 s of stamps that
    pass in a few ms) is waited for: the commands are the batch twin's exactly."""
    from concurrent.futures import ThreadPoolExecutor

    plant = run()[0]
    _, at_once = controller_commands(plant.model, wave=True, delay=0.5)
    slow_evaluation(monkeypatch, 0.2)
    with ThreadPoolExecutor(max_workers=1) as pool:
        core, threaded = controller_commands(plant.model, wave=True, delay=0.5, executor=pool, wait=True)
    assert np.array_equal(threaded, at_once) and core.planner.choice is not None and core.planner.late == 0


class Held:
    """An executor whose futures are done only when the test says so."""

    def __init__(self):
        from concurrent.futures import Future

        self.jobs, self.future = [], Future

    def submit(self, fn, arg):
        future = self.future()
        future.set_running_or_notify_cancel()  # running at once, as on a free worker: it can no longer be cancelled
        self.jobs.append((fn, arg, future))
        return future

    def finish(self, error: Exception | None = None):
        fn, arg, future = self.jobs.pop(0)
        if error is None:
            future.set_result(fn(arg))
        else:
            future.set_exception(error)


def test_without_waiting_a_late_choice_is_counted_and_takes_effect_when_done_and_a_failed_one_leaves_the_law():
    plant, _, t, states = run()
    config = plan_config(0.5)
    executor = Held()
    core = Controller(config, plan_model=plant.model, plan_executor=executor, plan_wait=False)
    law = Controller(config)
    sent = 0

    def step(k):
        nonlocal sent
        sent = feed_preview(core, sent, t[k] + 12.0)
        z = measured(plant.model, states[k])
        return core.on_measurement(t[k], z, 0.01), law.on_measurement(t[k], z, 0.01)

    k = 0
    while not executor.jobs:
        mine, reference = step(k)
        k += 1
    made = t[k - 1]
    while t[k] < made + 1.0:  # past its moment, not done: late, counted once; the law's command stands
        mine, reference = step(k)
        assert mine.coupling_cc == reference.coupling_cc and math.isnan(mine.diagnostics["law_plan"])
        k += 1
    assert core.planner.late == 1 and mine.diagnostics["law_plan_late"] == 1
    executor.finish()
    mine, _ = step(k)
    assert mine.diagnostics["law_plan"] == core.planner.choice.coupling_cc and core.planner.choice.stamp == made
    k += 1
    while not executor.jobs:  # the next choice fails: the law's target again, said in the diagnostics
        mine, _ = step(k)
        k += 1
    executor.finish(RuntimeError("no convergence"))
    while t[k] < core.planner.next_choice - 4.0 + 0.5:
        step(k)
        k += 1
    mine, _ = step(k)
    assert core.planner.choice is None and math.isnan(mine.diagnostics["law_plan"])
    assert mine.diagnostics["law_plan_failures"] == 1
    assert mine.diagnostics["law_plan_last_failure"] == "RuntimeError: no convergence"


def test_a_choice_that_never_comes_is_given_up_waited_for_or_not(monkeypatch):
    """A hung evaluation leaves the law's target: on the wall clock once law_plan_every has passed after the
    choice's moment, and with plan_wait after WAIT_LIMIT s of waiting (here 0.05 s)."""
    from gyropto_ros.control import predict

    plant, _, t, states = run()
    config = plan_config(0.25)
    monkeypatch.setattr(predict, "WAIT_LIMIT", 0.05)
    for wait in (False, True):
        executor = Held()  # its futures never finish
        core = Controller(config, plan_model=plant.model, plan_executor=executor, plan_wait=wait)
        law = Controller(config)
        sent, k = 0, 0
        while core.planner.failures == 0:
            sent = feed_preview(core, sent, t[k] + 12.0)
            z = measured(plant.model, states[k])
            mine, reference = core.on_measurement(t[k], z, 0.01), law.on_measurement(t[k], z, 0.01)
            assert mine.coupling_cc == reference.coupling_cc  # the law's command throughout
            k += 1
        made = executor.jobs[0][1].stamp
        if wait:  # at the choice's moment, after waiting
            assert t[k - 1] == pytest.approx(made + 0.25, abs=PERIOD)
            assert "not done after 0.05 s of waiting" in mine.diagnostics["law_plan_last_failure"]
        else:
            assert t[k - 1] == pytest.approx(made + 0.25 + 4.0, abs=PERIOD) and core.planner.late == 1
            assert "not done 4 s after its moment" in mine.diagnostics["law_plan_last_failure"]
        assert math.isnan(mine.diagnostics["law_plan"]) and core.planner.pending is None
        # no new request queues behind the evaluation given up while it still runs; once it ends, the next goes
        for _ in range(int(2.0 / PERIOD)):
            sent = feed_preview(core, sent, t[k] + 12.0)
            core.on_measurement(t[k], measured(plant.model, states[k]), 0.01)
            k += 1
        assert len(executor.jobs) == 1 and executor.jobs[0][1].stamp == made
        executor.finish()
        finished = t[k - 1]
        while not executor.jobs:
            core.on_measurement(t[k], measured(plant.model, states[k]), 0.01)
            k += 1
        assert executor.jobs[0][1].stamp == pytest.approx(max(made + 4.0, finished + PERIOD), abs=PERIOD)


def test_an_executor_that_is_shut_down_leaves_the_law():
    from concurrent.futures import ThreadPoolExecutor

    plant = run()[0]
    pool = ThreadPoolExecutor(max_workers=1)
    pool.shutdown()
    core, commands = controller_commands(plant.model, wave=True, delay=0.25, executor=pool, wait=False)
    _, law = controller_commands(None, wave=True)
    assert np.array_equal(commands, law) and core.planner.failures > 0
    assert core.planner.last_failure.startswith("not evaluated: cannot schedule new futures after")


def test_the_controller_takes_the_compiled_estimator_update_with_the_mode_and_the_float_path_without_it():
    """With a plan model (numba loaded for the mode) the estimator's update is the compiled one; the law alone
    keeps the float path."""
    pytest.importorskip("numba")
    plant = run()[0]
    assert Controller(plan_config(), plan_model=plant.model).estimator._kernel is not None
    assert Controller(plan_config()).estimator._kernel is None
