"""The slip estimator (gyropto_ros/control/estimator.py): discretisation, consistency, accuracy, angles, gaps."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from scipy.stats import chi2

from gyropto_ros.control import SlipEstimator, load_controller_config
from gyropto_ros.control.estimator import wrap

sys.path.insert(0, str(Path(__file__).resolve().parent))

CONFIG = load_controller_config()
QUANTUM = 2 * math.pi / CONFIG.counts_per_rev


def measure(angles, rng):
    """The encoders: noise, then rounding to the nearest count (as the simulator's sensor model)."""
    noisy = np.asarray(angles) + CONFIG.encoder_noise * rng.standard_normal(np.shape(angles))
    return np.round(noisy / QUANTUM) * QUANTUM


def synthetic_truth(rng, n, config=CONFIG, substeps=20):
    """Truth from the estimator's own stochastic model, integrated independently (Euler–Maruyama with
    ``substeps`` per sample), irregular sample times (4–6 ms) and a c_c that wanders in its range."""
    jp, cg = config.inertia_flywheel_polar, config.generator_cg
    x = np.array([rng.uniform(-math.pi, math.pi), -70.0 + rng.normal(0, 2), rng.normal(0, 5),
                  rng.uniform(-math.pi, math.pi), -69.0 + rng.normal(0, 2)])
    t, cc = 0.0, 0.05
    ts, xs, ccs = [], [], []
    for _ in range(n):
        ts.append(t), xs.append(x.copy()), ccs.append(cc)
        dt = rng.uniform(0.004, 0.006)
        cc = float(np.clip(cc + rng.normal(0, 0.002), config.coupling_cc_min, config.coupling_cc_max))
        h = dt / substeps
        for _ in range(substeps):
            fly_acc = -(cc * (x[4] - x[1]) + cg * x[4]) / jp
            x = x + h * np.array([x[1], x[2], 0.0, x[4], fly_acc])
            x[2] += math.sqrt(config.spin_axis_jerk_density * h) * rng.standard_normal()
            x[4] += math.sqrt(config.flywheel_accel_density * h) * rng.standard_normal()
        t += dt
    # ccs[k] is the c_c applied over the interval that ends at ts[k]
    return np.array(ts), np.array(xs), np.array([ccs[0]] + ccs[1:])


def run_filter(ts, z, ccs, config=CONFIG):
    est = SlipEstimator(config)
    xs, ps, nis = [], [], []
    for k in range(len(ts)):
        est.step(ts[k], z[k, 0], z[k, 1], ccs[k])
        xs.append(est.state), ps.append(est.covariance), nis.append(est.nis)
    return np.array(xs), np.array(ps), np.array(nis)


def reference_discretisation(dt, cc):
    """(F, Q) from scipy's expm and a quadrature of the noise integral."""
    a = np.zeros((5, 5))
    a[0, 1] = a[1, 2] = a[3, 4] = 1.0
    jp = CONFIG.inertia_flywheel_polar
    a[4, 1], a[4, 4] = cc / jp, -(cc + CONFIG.generator_cg) / jp
    qc = np.diag([0, 0, CONFIG.spin_axis_jerk_density, 0, CONFIG.flywheel_accel_density])
    taus = np.linspace(0, dt, 2001)
    q_ref = np.trapezoid([scipy.linalg.expm(a * s) @ qc @ scipy.linalg.expm(a * s).T for s in taus], taus, axis=0)
    return scipy.linalg.expm(a * dt), q_ref


def test_discretisation_matches_scipy_expm_and_quadrature():
    est = SlipEstimator(CONFIG)
    for dt, cc in [(0.005, 0.052), (0.3, 0.2), (0.9, 0.005)]:
        f, q = est.transition(dt, cc)
        f_ref, q_ref = reference_discretisation(dt, cc)
        np.testing.assert_allclose(f, f_ref, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(q, q_ref, rtol=1e-5, atol=1e-12 * np.abs(q_ref).max())


@pytest.mark.parametrize("dt, cc, f_error", [(0.005, 0.01234, 1e-9), (0.0051, 0.19999, 1e-9), (0.3, 0.1337, 3e-6)])
def test_discretisation_between_grid_values_of_cc_is_interpolated_within_its_stated_error(dt, cc, f_error):
    """Off the c_c grid, (F, Q) are interpolated: within 1e-9 of F at a sample interval, a few 1e-6 over a
    0.3 s gap (the error grows as dt²), against an exact discretisation at that c_c."""
    est = SlipEstimator(CONFIG)
    f, q = est.transition(dt, cc)
    f_ref, q_ref = reference_discretisation(dt, cc)
    assert np.abs(f - f_ref).max() < f_error * np.abs(f_ref).max()
    np.testing.assert_allclose(q, q_ref, rtol=1e-5, atol=1e-6 * np.abs(q_ref).max())


def test_nees_and_nis_within_95_percent_chi2_bounds_over_monte_carlo_runs():
    """M runs of synthetic truth: the run-averaged NEES (5 states) and NIS (2 angles) lie inside their 95 %
    χ² bounds at ≥ 90 % of the time steps after warm-up (≈ 95 % expected for a consistent filter), and
    their grand means are within 10 % of the dimensions."""
    rng = np.random.default_rng(7)
    runs, n, warm = 24, 300, 60
    nees = np.zeros((runs, n))
    nis = np.zeros((runs, n))
    for r in range(runs):
        ts, truth, ccs = synthetic_truth(rng, n)
        z = measure(truth[:, [0, 3]], rng)
        xs, ps, ni = run_filter(ts, z, ccs)
        err = xs - truth
        err[:, [0, 3]] = wrap(err[:, [0, 3]])
        nees[r] = np.einsum("ki,kij,kj->k", err, np.linalg.inv(ps), err)
        nis[r] = ni
    for values, dim in ((nees[:, warm:], 5), (nis[:, warm:], 2)):
        mean = values.mean(axis=0)
        lo, hi = chi2.ppf([0.025, 0.975], dim * runs) / runs
        inside = np.mean((mean >= lo) & (mean <= hi))
        assert inside >= 0.90, f"dim {dim}: run-averaged statistic inside [{lo:.2f}, {hi:.2f}] at {inside:.0%}"
        assert abs(values.mean() / dim - 1.0) < 0.10, f"dim {dim}: grand mean {values.mean():.3f}"


@pytest.fixture(scope="module")
def model_run():
    """60 s of the 4-DOF model (test placeholder hydro, the seed two-harmonic sea, c_c = 0.052)."""
    from model_helpers import HarmonicExcitation, placeholder_hydro

    from gyropto_ros.model import GyroptoModel, load_device, simulate

    device = load_device()
    model = GyroptoModel(device, placeholder_hydro(device), dof=4)
    # the seed two-harmonic sea (docs/model.md §9): η = 0.10 cos(πt) + 0.08 cos(0.8πt + 0.7) m,
    # ψ(0) = 3.5 rad, ψ̇(0) = −ω0
    sea = HarmonicExcitation([math.pi, 0.8 * math.pi], [0.10, 0.08], [0.0, 0.7])
    x0 = model.initial_state(ring=3.5, ring_speed=-math.pi)
    return simulate(model, sea, 60.0, 0.005, coupling_cc=0.052, x0=x0)


def test_slip_rmse_at_least_5x_below_finite_differences_on_the_4dof_model(model_run):
    r = model_run
    rng = np.random.default_rng(3)
    slip = r.velocities[:, 4] - r.velocities[:, 3]
    assert np.std(slip) > 0.3, "the run must have a lively slip for this test to mean something"
    z = measure(r.positions[:, [3, 4]], rng)
    xs, _, nis = run_filter(r.t, z, r.coupling_cc)
    warm = 400  # 2 s
    kf_rmse = np.sqrt(np.mean((xs[warm:, 4] - xs[warm:, 1] - slip[warm:]) ** 2))
    fd = np.diff(z[:, 1] - z[:, 0]) / np.diff(r.t)
    fd_rmse = np.sqrt(np.mean((fd - 0.5 * (slip[1:] + slip[:-1]))[warm:] ** 2))
    assert kf_rmse * 5 <= fd_rmse, f"slip RMSE: filter {kf_rmse:.4f} rad/s, finite differences {fd_rmse:.4f}"
    print(f"slip RMSE filter {kf_rmse:.4f}, finite differences {fd_rmse:.4f}, NIS {np.mean(nis[warm:]):.2f}")
    # innovations on real dynamics stay near their predicted size (NIS mean of 2 angles)
    assert 1.4 < np.mean(nis[warm:]) < 2.6, np.mean(nis[warm:])


def test_wrapped_and_unwrapped_encoders_give_the_same_estimates(model_run):
    r = model_run
    k = slice(0, 2000)
    rng = np.random.default_rng(5)
    z = measure(r.positions[k][:, [3, 4]], rng)
    a, _, _ = run_filter(r.t[k], z, r.coupling_cc[k])
    b, _, _ = run_filter(r.t[k], wrap(z), r.coupling_cc[k])
    np.testing.assert_allclose(a[:, [1, 2, 4]], b[:, [1, 2, 4]], atol=1e-6)


def test_dropped_messages_are_bridged_by_prediction(model_run):
    """60 ms without measurements (12 dropped samples): the filter predicts through; the slip error just
    after the gap stays below 0.3 rad/s and the slip variance rose during the gap."""
    r = model_run
    rng = np.random.default_rng(9)
    z = measure(r.positions[:, [3, 4]], rng)
    keep = np.ones(len(r.t), bool)
    keep[3000:3012] = False
    est = SlipEstimator(CONFIG)
    var_before = None
    for k in np.flatnonzero(keep)[:3200]:
        est.step(r.t[k], z[k, 0], z[k, 1], r.coupling_cc[k])
        if k == 2999:
            var_before = est.estimate().slip_variance
        if k == 3012:
            e = est.estimate()
            true_slip = r.velocities[k, 4] - r.velocities[k, 3]
            assert abs(e.slip - true_slip) < 0.3, (e.slip, true_slip)
    assert var_before is not None
    est2 = SlipEstimator(CONFIG)
    for k in range(3000):
        est2.step(r.t[k], z[k, 0], z[k, 1], r.coupling_cc[k])
    f, q = est2.transition(r.t[3012] - r.t[2999], 0.052)
    p_pred = f @ est2.covariance @ f.T + q
    assert p_pred[4, 4] + p_pred[1, 1] - 2 * p_pred[1, 4] > 2 * var_before


def test_ambiguous_angle_after_a_long_gap_reinitialises():
    cfg = CONFIG.replace(time_jump_forward=100.0)
    est = SlipEstimator(cfg)
    for k in range(200):
        est.step(k * 0.005, -70.0 * k * 0.005, -69.0 * k * 0.005, 0.052)
    assert est.step(0.995 + 50.0, 0.0, 0.0, 0.052) == "angle ambiguous after a gap"
    assert est.estimate().spin_axis_speed == 0.0


@pytest.mark.parametrize("measured", [(0, 3), (0,), (3,)])
def test_the_float_update_is_the_joseph_form_update_of_the_measured_angles(measured):
    from gyropto_ros.control.estimator import SPIN_ANGLE, kalman_update

    rng = np.random.default_rng(len(measured) + measured[0])
    a = rng.normal(size=(5, 5)) * np.array([1e-3, 1.0, 30.0, 1e-3, 1.0])  # scales as the filter's states
    p = a @ a.T + 1e-8 * np.eye(5)
    x, r = rng.normal(size=5), 3e-7
    y = rng.normal(scale=1e-3, size=2)  # innovations of (spin, fly)
    rows = [0 if i == SPIN_ANGLE else 1 for i in measured]  # the measured angles among (spin, fly)
    h = np.eye(5)[list(measured)]
    s = h @ p @ h.T + r * np.eye(len(measured))
    gain = p @ h.T @ np.linalg.inv(s)
    joseph = (np.eye(5) - gain @ h) @ p @ (np.eye(5) - gain @ h).T + r * gain @ gain.T
    s_inv = np.zeros((2, 2))  # in (spin, fly) coordinates, the row and column of a left-out angle zero
    s_inv[np.ix_(rows, rows)] = np.linalg.inv(s)
    y_used = np.where(np.isin([0, 1], rows), y, 0.0)
    new_x, new_p = kalman_update(x.tolist(), p.tolist(), y_used[0], y_used[1], (s_inv[0, 0], s_inv[0, 1], s_inv[1, 1]))
    new_p = np.array(new_p)
    np.testing.assert_allclose(new_x, x + gain @ y[rows], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(new_p, joseph, rtol=1e-9, atol=1e-12 * np.abs(p).max())
    assert np.array_equal(new_p, new_p.T)  # exactly symmetric


def test_the_compiled_update_agrees_with_the_float_path_to_every_bit():
    """``SlipEstimator(compiled=True)`` (``update_arrays`` under numba) against the float path on one stream
    that visits every branch: both encoders, each one left out, none (prediction only), a gap past the angle's
    ambiguity with an encoder out (predicted on) and with both (re-initialised), a non-finite angle (diverged)
    and angles that wrap. State, covariance, NIS, innovations, adaptation and the returned reasons all equal."""
    pytest.importorskip("numba")
    rng = np.random.default_rng(7)
    ts, xs, ccs = synthetic_truth(rng, 1500)
    z = measure(xs[:, [0, 3]], rng)
    z[200:260] = wrap(z[200:260])
    uses = [(True, True)] * len(ts)
    for k in range(300, 340):
        uses[k] = (k % 3 != 0, k % 3 != 1)  # spin out, flywheel out, both in
    uses[350] = (False, False)
    ts = ts.copy()
    ts[600:] += 4.0  # a 4 s gap: the predicted angles ambiguous, one encoder out at its first sample
    uses[600] = (True, False)
    ts[900:] += 4.0  # again, both encoders in: re-initialised
    z[1200, 1] = math.nan  # a non-finite angle: the filter diverges and starts afresh
    floats, compiled = SlipEstimator(CONFIG), SlipEstimator(CONFIG, compiled=True)
    assert compiled._kernel is not None and floats._kernel is None
    reasons = []
    for k in range(len(ts)):
        got = [e.step(ts[k], z[k, 0], z[k, 1], ccs[k], uses[k]) for e in (floats, compiled)]
        assert got[0] == got[1], k
        reasons.append(got[0])
        assert np.array_equal(floats.state, compiled.state, equal_nan=True), k
        assert np.array_equal(floats.covariance, compiled.covariance, equal_nan=True), k
        assert floats.nis == compiled.nis or (math.isnan(floats.nis) and math.isnan(compiled.nis)), k
        assert np.array_equal(floats.innovation_sigma, compiled.innovation_sigma, equal_nan=True), k
        assert floats.adaptation == compiled.adaptation, k
        assert floats.estimate() == compiled.estimate(), k
    assert {"initialised", "angle ambiguous after a gap", "filter diverged"} <= set(reasons)
    assert reasons[600] is None and reasons[900] == "angle ambiguous after a gap"
