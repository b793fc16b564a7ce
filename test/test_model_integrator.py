"""Fixed-step RK4 (compiled kernel and reference) against each other and against a tight adaptive solution."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gyropto_ros.model import (
    DEFAULT_STEP,
    GyroptoModel,
    SpectralExcitation,
    Stepper,
    load_device,
    load_hydrodynamics,
    simulate,
)
from gyropto_ros.waves import harmonics

DEVICE = load_device()
HYDRO = load_hydrodynamics(DEVICE)
OMEGA = np.pi
SEA = SpectralExcitation(HYDRO, harmonics([(OMEGA, 0.1, 0.0), (0.8 * OMEGA, 0.05, 0.7)]))


def _model(dof, location="flywheel"):
    return GyroptoModel(DEVICE, HYDRO, dof=dof, generator_location=location)


def _x0(model):
    return model.initial_state(ring=3.5, ring_speed=-OMEGA, float_pitch=0.02)


@pytest.mark.parametrize("dof,location", [(3, "flywheel"), (4, "flywheel"), (4, "spin_shaft")])
def test_compiled_kernel_equals_reference_rk4(dof, location):
    model = _model(dof, location)
    x0 = _x0(model)
    fast = Stepper(model, DEFAULT_STEP, compiled=True).advance(0.0, x0, 2.0, 0.052, SEA)
    slow = Stepper(model, DEFAULT_STEP, compiled=False).advance(0.0, x0, 2.0, 0.052, SEA)
    scale = np.maximum(np.abs(slow), 1.0)
    assert np.max(np.abs(fast - slow) / scale) <= 1e-11
    assert abs(fast[2] - x0[2]) > 5.0  # the ring turned


def test_advance_splits_an_interval_into_equal_steps_and_records_every_k():
    model = _model(4)
    stepper = Stepper(model, 0.003)
    rec, x, h = stepper.run(0.0, _x0(model), 0.01, 0.052, SEA, record_every=2)
    assert h == pytest.approx(0.0025)  # 4 steps of 2.5 ms, not 3 ms + remainder
    assert rec.shape == (2, model.n_states)
    np.testing.assert_array_equal(rec[-1], x)
    # the same end state in two advances (excitation sampled on the same stage grid)
    x_half = stepper.advance(0.0, _x0(model), 0.005, 0.052, SEA)
    x_two = stepper.advance(0.005, x_half, 0.005, 0.052, SEA)
    np.testing.assert_allclose(x_two, x, rtol=1e-13, atol=1e-13)


def _adaptive(model, x0, duration, cc):
    def f(t, x):
        m1, m3 = SEA.moments(np.array([t]))
        return model.rhs(t, x, cc, m1[0], m3[0])

    return solve_ivp(f, (0.0, duration), x0, method="DOP853", rtol=1e-11, atol=1e-11).y[:, -1]


@pytest.mark.slow
@pytest.mark.parametrize("dof", [3, 4])
def test_fixed_step_agrees_with_tight_adaptive_solution_at_the_default_step(dof):
    """State error after 20 s of a two-harmonic sea, relative to each component's scale (max(|x|, 1)):
    ≤ 1e-4 (docs/model.md records the measured value)."""
    model = _model(dof)
    x0 = _x0(model)
    duration = 20.0
    ref = _adaptive(model, x0, duration, 0.052)
    fixed = simulate(model, SEA, duration, coupling_cc=0.052, x0=x0).states[-1]
    err = np.max(np.abs(fixed - ref) / np.maximum(np.abs(ref), 1.0))
    assert err <= 1e-4
    # a coarse step must be visibly worse: the comparison can fail
    coarse = simulate(model, SEA, duration, coupling_cc=0.052, x0=x0, step=0.005).states[-1]
    assert np.max(np.abs(coarse - ref) / np.maximum(np.abs(ref), 1.0)) > 10 * err
