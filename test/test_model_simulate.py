"""simulate(): control-period sampling, the controller hook, and the batch/per-period paths agreeing."""

import numpy as np
import pytest

from gyropto_ros.model import GyroptoModel, SpectralExcitation, load_device, load_hydrodynamics, simulate
from gyropto_ros.waves import regular

DEVICE = load_device()
HYDRO = load_hydrodynamics(DEVICE)
SEA = SpectralExcitation(HYDRO, regular(period=2.0, amplitude=0.1))
MODEL = GyroptoModel(DEVICE, HYDRO, dof=4)
X0 = MODEL.initial_state(ring=3.5, ring_speed=-np.pi)


def test_constant_controller_gives_the_same_run_as_the_chunked_batch_path():
    calls = []

    def controller(t, positions, velocities, cc_applied):
        calls.append((t, positions.copy(), velocities.copy(), cc_applied))
        return 0.052

    a = simulate(MODEL, SEA, 2.0, coupling_cc=0.052, x0=X0)
    b = simulate(MODEL, SEA, 2.0, coupling_cc=0.052, x0=X0, controller=controller)
    assert a.t.shape == (401,) and a.t[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(b.states, a.states, rtol=1e-12, atol=1e-12)
    assert len(calls) == 400  # once per control period
    t, pos, vel, cc = calls[7]
    assert t == pytest.approx(7 * 0.005) and cc == 0.052
    np.testing.assert_allclose(pos, MODEL.joint_positions(a.states[7]))
    np.testing.assert_allclose(vel, MODEL.joint_velocities(a.states[7]))
    assert pos.shape == (5,) and vel[3] == pytest.approx(DEVICE.gear_ratio * vel[2])


def test_controller_command_is_held_over_the_next_period_and_recorded():
    def step_up(t, positions, velocities, cc_applied):
        return 0.0 if t < 1.0 else 0.2

    r = simulate(MODEL, SEA, 2.0, x0=X0, controller=step_up)
    assert np.all(r.coupling_cc[r.t < 1.0 - 1e-9] == 0.0)
    assert np.all(r.coupling_cc[r.t >= 1.0 - 1e-9] == 0.2)
    # no coupling in the first second: no coupling loss, the free flywheel barely changes speed
    assert np.ptp(r.flywheel_speed[r.t < 1.0]) < 2.0
    assert r.coupling_loss[r.t < 1.0 - 1e-9].max() == 0.0 and r.coupling_loss[-1] > 0.0


def test_controller_returning_a_negative_or_nan_coupling_is_an_error():
    with pytest.raises(ValueError, match="coupling_cc = -0.1 at t = 0.0"):
        simulate(MODEL, SEA, 0.1, x0=X0, controller=lambda *a: -0.1)
    with pytest.raises(ValueError, match="must be finite"):
        simulate(MODEL, SEA, 0.1, x0=X0, controller=lambda *a: float("nan"))


def test_state_shape_is_checked():
    with pytest.raises(ValueError, match="the model has 16 states"):
        simulate(MODEL, SEA, 0.1, x0=np.zeros(8))
