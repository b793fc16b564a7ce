"""The float inertia's online identification (control/identify_float.py) and the predictive mode's use of it."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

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


def measured(model, state):
    angles = quantise(model.joint_positions(state), [4096] * 5)
    return (angles + math.pi) % (2 * math.pi) - math.pi


def fed_planner(identify=(1.0, 120.0, 20.0), every: float = 4.0, until: float | None = None):
    """A planner of the configured device fed the lighter float's run (encoders, and the preview ``AHEAD`` s
    ahead), asked for a choice's request every ``every`` s: (planner, the last request, the simulated J1)."""
    simulated, spectrum, t, states = lighter_float_run()
    configured = evaluate.assemble(())[0].model
    planner = Planner(configured)
    sent, request = 0, None
    for k in range(len(t) if until is None else int(until / PERIOD)):
        while sent * WAVE_PERIOD <= t[k] + AHEAD:
            planner.preview.add(sent * WAVE_PERIOD, float(spectrum.elevation(np.array([sent * WAVE_PERIOD]))[0]))
            sent += 1
        planner.observe(t[k], measured(simulated.model, states[k]))
        if k % int(every / PERIOD) == 0 and planner.can_choose(t[k], 8.0):
            request = planner.request(t[k], 0.01, 0.01, (0.1, 8e-4), every, 8.0, 0.3, 0.1,
                                      identify_float=identify)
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


def test_the_identified_float_is_used_only_after_its_min_time_and_off_is_the_model_s_own():
    configured = evaluate.assemble(())[0].model.device.inertia_float
    _, early, _ = fed_planner(identify=(1.0, 120.0, 1e6))
    assert early.plant[2] == configured  # not yet the min time of windows behind it
    planner, off, _ = fed_planner(identify=(0.0, 120.0, 20.0))
    assert off.plant[2] == configured and planner.float.weight == 0.0
    assert planner.model_for(off.plant) is planner.model_for((0.1, 8e-4))  # the device file's float itself
    planner, _, _ = fed_planner(identify=None)
    assert planner.float.weight == 0.0


def test_an_identified_float_out_of_range_is_not_used():
    planner, _, _ = fed_planner(until=30.0)
    ident = planner.float
    assert ident.weight > 20.0
    for factor, used in ((IDENTIFIED_RANGE[1] * 1.01, False), (IDENTIFIED_RANGE[0] * 0.99, False), (0.9, True)):
        ident.xy = ident.xx * factor * ident.configured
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
    request = planner.request(t[k], 0.01, 0.01, (0.1, 8e-4), 4.0, 8.0, 0.3, 0.1, identify_float=(1.0, 120.0, 20.0))
    assert request is not None and request.plant[2] == found  # the rows before stand
    assert planner.float_failures == 1 and "FloatingPointError: a row of NaNs" in planner.last_float_failure
    assert planner.float.start is None
