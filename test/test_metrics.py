import numpy as np
import pytest

from gyropto_ros import metrics


def test_trailing_mean_of_constant_is_constant_on_irregular_grid():
    t = np.cumsum(np.random.default_rng(1).uniform(0.01, 0.2, 500))
    assert np.allclose(metrics.trailing_mean(t, np.full_like(t, 3.0), 10.0), 3.0)


def test_trailing_mean_of_ramp_lags_by_half_the_window():
    t = np.linspace(0, 100, 10001)
    m = metrics.trailing_mean(t, t, 10.0)
    assert m[-1] == pytest.approx(95.0, abs=1e-9)


def test_loss_of_sync_detected_when_ring_slows():
    t = np.linspace(0, 200, 20001)
    w = np.where(t < 80, -3.14, 0.0)  # ring turning the negative way, then stopping
    lost = metrics.loss_of_sync_time(t, w, 3.14)
    # 10 s mean of |ψ̇| drops below 0.75 ω0 once 2.5 s of zero speed are in the window
    assert lost == pytest.approx(82.5, abs=0.05)
    assert metrics.sync_retention(t, w, 3.14) == pytest.approx(82.5 / 200, abs=1e-3)


def test_sync_never_lost_when_locked():
    t = np.linspace(0, 100, 1001)
    assert metrics.loss_of_sync_time(t, 3.14 + 0.1 * np.sin(6.28 * t), 3.14) is None


def test_coefficient_of_variation():
    assert metrics.coefficient_of_variation([1.0, 3.0]) == pytest.approx(0.5)


def test_non_increasing_time_rejected():
    with pytest.raises(ValueError, match="strictly increasing"):
        metrics.trailing_mean(np.array([0.0, 1.0, 1.0]), np.zeros(3), 1.0)


@pytest.mark.parametrize("sense", [1.0, -1.0])
@pytest.mark.parametrize("phase_deg", [-60.0, -30.0, 0.0, 45.0, 90.0])
def test_lock_utilisation_is_the_share_of_the_drive_a_rotating_tilt_gives_the_ring(sense, phase_deg):
    """A float tilt that co-rotates with the ring at a fixed phase γ: the drive ``G v`` averaged, over its
    capacity ``|G| |ψ̇| Φ``, is the utilisation (computed from the velocities here, from the angles there)."""
    from gyropto_ros.metrics import lock_utilisation

    omega, tilt, gamma = np.pi, 0.1, np.radians(phase_deg)  # T = 2 s: both windows hold whole periods
    t = np.arange(0.0, 40.0, 0.005)
    ring = sense * omega * t + 0.3
    tilt_vector = tilt * np.exp(1j * (gamma - ring))  # φ1 + i φ3
    pitch, yaw = tilt_vector.real + 0.02, tilt_vector.imag - 0.01  # offsets: removed by the detrend
    rate = -1j * sense * omega * tilt_vector  # d/dt (φ1 + i φ3)
    v = rate.real * np.cos(ring) - rate.imag * np.sin(ring)
    g = sense * 7.0  # the flywheel's angular momentum turns with the ring
    drive_share = np.mean(g * v) / (abs(g) * omega * tilt) * sense  # > 0: along the ring's motion
    u = lock_utilisation(t, pitch, yaw, ring, np.full_like(t, sense * omega))
    late = t > 20.0
    assert np.allclose(u[late], drive_share, atol=2e-3), (u[late].min(), u[late].max(), drive_share)
