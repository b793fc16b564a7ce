"""The 3-DOF and 4-DOF equations of motion against a sympy derivation, and their conservation laws."""

import functools

import numpy as np
import pytest
import sympy as sp

from gyropto_ros.model import GyroptoModel, SpectralExcitation, Stepper, load_device, load_hydrodynamics, simulate
from gyropto_ros.model.integrator import kernel_rhs
from gyropto_ros.waves import regular
from model_helpers import SimpleHydro, placeholder_hydro

DEVICE = load_device()
HYDRO = load_hydrodynamics(DEVICE)  # BEM coefficients, order-4 radiation fits (8 states)
OMEGA = np.pi
HARMONIC = SpectralExcitation(HYDRO, regular(period=2.0, amplitude=0.1))


@functools.lru_cache(maxsize=None)
def lagrange_equations(dof: int, generator_location: str):
    """Mass matrix M(q) and the rest f(q, q̇, …) of Lagrange's equations M q̈ + f = 0, derived by sympy
    from the rigid-body kinetic energy of float, ring and flywheel (angular velocities in the float frame),
    with the generalised forces of docs/model.md. Returns numeric functions."""
    t = sp.symbols("t")
    J1f, Ird, Irp, Jp, Jd, N, cg, cc, K1, K3, Ap, Ay, m1, m3, r1, r3 = sp.symbols(
        "J1f Ird Irp Jp Jd N cg cc K1 K3 Ap Ay m1 m3 r1 r3")
    names = ["phi1", "phi3", "psi", "vth"][:dof]
    q = [sp.Function(n)(t) for n in names]
    qd = [sp.diff(x, t) for x in q]
    qdd = [sp.diff(x, t, 2) for x in q]
    phi1d, phi3d, psid = qd[0], qd[1], qd[2]
    psi = q[2]
    # float angular velocity (b1, b3 components, small angles); spin axis s, in-plane normal e, lever b2
    u = phi1d * sp.sin(psi) + phi3d * sp.cos(psi)  # along s
    v = phi1d * sp.cos(psi) - phi3d * sp.sin(psi)  # along e
    spin = N * psid if dof == 3 else qd[3]  # flywheel spin relative to the ring frame
    T_float = sp.Rational(1, 2) * J1f * (phi1d ** 2 + phi3d ** 2)
    T_ring = sp.Rational(1, 2) * Ird * (phi1d ** 2 + phi3d ** 2) + sp.Rational(1, 2) * Irp * psid ** 2
    T_fly = sp.Rational(1, 2) * Jp * (u + spin) ** 2 + sp.Rational(1, 2) * Jd * (v ** 2 + psid ** 2)
    T_added = sp.Rational(1, 2) * (Ap * phi1d ** 2 + Ay * phi3d ** 2)
    V = sp.Rational(1, 2) * (K1 * q[0] ** 2 + K3 * q[1] ** 2)
    L = T_float + T_ring + T_fly + T_added - V
    # generalised forces: excitation and radiation on the float; coupling; generator by virtual work
    Q = [m1 - r1, m3 - r3, 0, 0][:dof]
    if dof == 3:
        Q[2] = -N * (cg * N * psid)  # M_g = c_g θ̇ on the spin shaft, δθ = N δψ
    else:
        Mc = cc * (qd[3] - N * psid)
        Q[2] = N * Mc
        Q[3] = -Mc
        if generator_location == "flywheel":
            Q[3] += -cg * qd[3]
        else:
            Q[2] += -N * cg * N * psid
    eqs = [sp.diff(sp.diff(L, qd[i]), t) - sp.diff(L, q[i]) - Q[i] for i in range(dof)]
    a = sp.symbols(f"a0:{dof}")
    vel = sp.symbols(f"w0:{dof}")
    pos = sp.symbols(f"p0:{dof}")
    subs = {qdd[i]: a[i] for i in range(dof)}
    eqs = [e.subs(subs) for e in eqs]
    subs = {qd[i]: vel[i] for i in range(dof)}
    eqs = [e.subs(subs) for e in eqs]
    subs = {q[i]: pos[i] for i in range(dof)}
    eqs = [e.subs(subs) for e in eqs]
    M = sp.Matrix([[sp.diff(e, ai) for ai in a] for e in eqs])
    f = sp.Matrix([e.subs({ai: 0 for ai in a}) for e in eqs])
    args = (pos, vel, (J1f, Ird, Irp, Jp, Jd, N, cg, cc, K1, K3, Ap, Ay, m1, m3, r1, r3))
    return sp.lambdify(args, M, "numpy"), sp.lambdify(args, f, "numpy")


def _sympy_accelerations(model, x, cc, m1, m3):
    d = model.device
    h = model.hydro
    Mf, ff = lagrange_equations(model.dof, model.generator_location)
    k = model.dof
    r1, r3 = model.radiation_moments(x)
    consts = (d.inertia_float_lever, d.inertia_ring_diametral, d.inertia_ring_polar, d.inertia_flywheel_polar,
              d.inertia_flywheel_diametral, d.gear_ratio, d.generator_cg, cc, h.stiffness_pitch, h.stiffness_yaw,
              h.added_mass_pitch, h.added_mass_yaw, m1, m3, r1, r3)
    M = np.array(Mf(x[:k], x[k:2 * k], consts), dtype=float)
    f = np.array(ff(x[:k], x[k:2 * k], consts), dtype=float).reshape(-1)
    return np.linalg.solve(M, -f)


def _random_states(model, rng, n):
    for _ in range(n):
        x = np.zeros(model.n_states)
        k = model.dof
        x[:k] = rng.uniform(-0.3, 0.3, k)
        x[2] = rng.uniform(-np.pi, np.pi)
        x[k:2 * k] = rng.uniform(-2, 2, k)
        x[k + 2] = rng.uniform(-4, 4)
        if k == 4:
            x[3] = rng.uniform(-10, 10)
            x[7] = rng.uniform(-90, 90)
        x[2 * k:] = rng.normal(0, 0.1, model.n_states - 2 * k)
        yield x


@pytest.mark.parametrize("dof,location", [(3, "flywheel"), (4, "flywheel"), (4, "spin_shaft")])
def test_rhs_matches_sympy_lagrange_equations_at_random_states(dof, location):
    model = GyroptoModel(DEVICE, HYDRO, dof=dof, generator_location=location)
    rng = np.random.default_rng(20260 + dof)
    worst = 0.0
    for x in _random_states(model, rng, 25):
        cc, m1, m3 = rng.uniform(0, 0.3), rng.normal(0, 100), rng.normal(0, 50)
        expected = _sympy_accelerations(model, x, cc, m1, m3)
        for got in (model.rhs(0.0, x, cc, m1, m3), kernel_rhs(model, x, cc, m1, m3)):
            acc = got[dof:2 * dof]
            worst = max(worst, np.max(np.abs(acc - expected)) / np.max(np.abs(expected)))
            np.testing.assert_array_equal(got[:dof], x[dof:2 * dof])
    assert worst <= 1e-9


def test_seed_eq3_mass_matrix_is_reproduced_term_by_term():
    """Seed eq. 3 with Jp = 2 J3 (thin disc): M = [[J1+J3 s², J3 s c, 2N J3 s], [., J1+J3 c², 2N J3 c],
    [., ., J2]] (no added mass)."""
    model = GyroptoModel(DEVICE, SimpleHydro(DEVICE.stiffness_pitch, DEVICE.stiffness_yaw, 0.0, 0.0), dof=3)
    psi = 0.7
    s, c = np.sin(psi), np.cos(psi)
    J1, J3, N, J2 = DEVICE.inertia_float, DEVICE.inertia_gyro, DEVICE.gear_ratio, DEVICE.inertia_ring
    expected = np.array([[J1 + J3 * s * s, J3 * s * c, 2 * N * J3 * s],
                         [J3 * s * c, J1 + J3 * c * c, 2 * N * J3 * c],
                         [2 * N * J3 * s, 2 * N * J3 * c, J2]])
    np.testing.assert_allclose(model.mass_matrix(model.initial_state(ring=psi)), expected, rtol=1e-14)


@pytest.mark.parametrize("dof", [3, 4])
def test_energy_is_half_qdot_mass_matrix_qdot_plus_springs_for_one_state_and_arrays(dof):
    model = GyroptoModel(DEVICE, HYDRO, dof=dof)
    states = np.array(list(_random_states(model, np.random.default_rng(7), 5)))
    k = dof
    for x in states:
        qd = x[k:2 * k]
        expected = 0.5 * qd @ model.mass_matrix(x) @ qd + 0.5 * (HYDRO.stiffness_pitch * x[0] ** 2
                                                                + HYDRO.stiffness_yaw * x[1] ** 2)
        assert model.energy(x) == pytest.approx(expected, rel=1e-13)
    np.testing.assert_allclose(model.energy(states), [model.energy(x) for x in states], rtol=1e-15)
    r1, r3 = model.radiation_moments(states)
    np.testing.assert_allclose(r1, [model.radiation_moments(x)[0] for x in states], rtol=1e-15)


@pytest.mark.parametrize("dof", [3, 4])
def test_energy_is_conserved_without_waves_generator_coupling_and_radiation(dof):
    from dataclasses import replace

    device = replace(DEVICE, generator_cg=0.0)
    model = GyroptoModel(device, placeholder_hydro(device, radiation=False), dof=dof)
    x0 = model.initial_state(float_pitch=0.08, float_yaw=-0.05, ring=0.4, ring_speed=-3.0,
                             float_yaw_speed=0.2, flywheel_speed=-60.0)
    x = Stepper(model).advance(0.0, x0, 30.0, coupling_cc=0.0, excitation=None)
    e0, e1 = model.energy(x0), model.energy(x)
    assert abs(e1 - e0) / e0 <= 1e-8
    # and the motion was not trivial: the ring turned and the float swung
    assert abs(x[2] - x0[2]) > 50


def _locked_run(model, duration, cc, step=None):
    x0 = model.initial_state(ring=3.5, ring_speed=-OMEGA)
    kw = {} if step is None else {"step": step}
    return simulate(model, HARMONIC, duration, coupling_cc=cc, x0=x0, **kw)


def test_stiff_coupling_reproduces_the_3dof_trajectory():
    """c_c → ∞: the 4-DOF ring speed converges to the 3-DOF one, the gap shrinking like 1/c_c."""
    three = _locked_run(GyroptoModel(DEVICE, HYDRO, dof=3), 20.0, 0.0)
    four = GyroptoModel(DEVICE, HYDRO, dof=4)
    gaps = []
    for cc in (0.5, 2.0, 8.0):
        lam = cc * (1 / DEVICE.inertia_flywheel_polar + DEVICE.gear_ratio ** 2 / DEVICE.inertia_ring_free)
        r = _locked_run(four, 20.0, cc, step=1.0 / lam)
        gaps.append(np.max(np.abs(r.ring_speed - three.ring_speed)) / np.max(np.abs(three.ring_speed)))
    assert gaps[2] < 2e-3
    assert gaps[0] / gaps[2] > 8  # ~16 for 1/c_c
    # the 3-DOF run itself is the synchronised one (not two models both at rest)
    assert abs(np.mean(three.ring_speed[-1000:])) == pytest.approx(OMEGA, rel=0.02)


def test_steady_slip_equals_cg_over_cc_plus_cg_in_a_locked_harmonic_sea():
    model = GyroptoModel(DEVICE, HYDRO, dof=4, generator_location="flywheel")
    cc = 0.052
    r = _locked_run(model, 200.0, cc)
    last = r.t >= 140.0  # the phase transient of the lock has died out
    spin = DEVICE.gear_ratio * r.ring_speed[last]
    fly = r.flywheel_speed[last]
    assert abs(np.mean(r.ring_speed[last])) == pytest.approx(OMEGA, rel=0.01)  # locked
    slip = (np.mean(spin) - np.mean(fly)) / np.mean(spin)
    assert slip == pytest.approx(DEVICE.generator_cg / (cc + DEVICE.generator_cg), rel=0.01)


@pytest.mark.parametrize("location", ["flywheel", "spin_shaft"])
def test_energy_balance_of_a_4dof_wave_run_closes(location):
    model = GyroptoModel(DEVICE, HYDRO, dof=4, generator_location=location)
    r = _locked_run(model, 60.0, 0.052)
    b = r.energy_balance()
    assert b["wave_work"] > 100.0 and b["generator_work"] > 50.0 and b["coupling_work"] > 0.5
    assert b["radiation_work"] > 1.0
    assert abs(b["residual"]) <= 0.01 * b["wave_work"]
