"""Fixed-step RK4 integration of the GyroPTO model, with a numba-compiled kernel.

The excitation is sampled once per advance on the RK4 stage grid t0 + k·h/2, k = 0…2n (no Python
callbacks inside the compiled loop). The kernel eliminates the equations of ``dynamics.py`` by hand
(Schur complement of the flywheel or ring row, then a 2×2 solve); ``Stepper(..., compiled=False)`` runs the
same RK4 on the reference ``GyroptoModel.rhs`` (mass matrix + ``numpy.linalg.solve``), which the tests
compare it with.

Default step ``DEFAULT_STEP`` = 1 ms: the fastest mode is the coupling slip, decay rate
λ ≈ c_c (1/Jp + N²/J2r) ≈ 265 s⁻¹ at c_c = 0.052 (h·λ = 0.27, RK4 is stable to h·λ ≈ 2.8, i.e. up to
c_c ≈ 0.5 N m s); the state error against a tight adaptive solution is documented in docs/model.md.
"""

from __future__ import annotations

import math

import numpy as np

from gyropto_ros.model.dynamics import (
    P_GEN_SPIN,
    P_INERTIA_PITCH,
    P_INERTIA_YAW,
    P_J2,
    P_J3,
    P_JP,
    P_K1,
    P_K3,
    P_N,
    P_CG,
    P_DOF,
    GyroptoModel,
)

DEFAULT_STEP = 1e-3  # s

try:  # numba is in requirements.txt; the pure-Python fallback keeps the model usable without it
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def njit(*args, **kwargs):
        if args and callable(args[0]):
            return args[0]
        return lambda f: f


@njit(cache=True)
def _rhs_kernel(x, m1, m3, cc, p, Ap, Bp, Cp, Dp, Ay, By, Cy, Dy, out):
    """dx/dt into ``out`` (scalar form of GyroptoModel.rhs)."""
    dof = int(p[P_DOF] + 0.5)
    k = dof
    npit = Bp.shape[0]
    nyaw = By.shape[0]
    phi1 = x[0]
    phi3 = x[1]
    psi = x[2]
    d1 = x[k]
    d3 = x[k + 1]
    dpsi = x[k + 2]
    s = math.sin(psi)
    c = math.cos(psi)
    a1 = p[P_INERTIA_PITCH]
    a3 = p[P_INERTIA_YAW]
    J3 = p[P_J3]
    Jp = p[P_JP]
    J2 = p[P_J2]
    N = p[P_N]
    cg = p[P_CG]
    u = d1 * s + d3 * c
    v = d1 * c - d3 * s
    # radiation
    base = 2 * k
    r1 = Dp * d1
    for i in range(npit):
        r1 += Cp[i] * x[base + i]
    r3 = Dy * d3
    for i in range(nyaw):
        r3 += Cy[i] * x[base + npit + i]
    Q1 = -p[P_K1] * phi1 - r1 + m1
    Q3 = -p[P_K3] * phi3 - r3 + m3
    if dof == 3:
        G = J3 * u + Jp * N * dpsi
        f1 = Q1 - (c * dpsi * G + s * J3 * v * dpsi)
        f3 = Q3 - (-s * dpsi * G + c * J3 * v * dpsi)
        fpsi = -N * N * cg * dpsi + J3 * u * v
        b = Jp * N
        kap = J3 - b * b / J2
        g1 = f1 - b * s * fpsi / J2
        g3 = f3 - b * c * fpsi / J2
        m11 = a1 + kap * s * s
        m33 = a3 + kap * c * c
        m13 = kap * s * c
        det = m11 * m33 - m13 * m13
        dd1 = (m33 * g1 - m13 * g3) / det
        dd3 = (m11 * g3 - m13 * g1) / det
        ddpsi = (fpsi - b * (s * dd1 + c * dd3)) / J2
        out[0] = d1
        out[1] = d3
        out[2] = dpsi
        out[3] = dd1
        out[4] = dd3
        out[5] = ddpsi
    else:
        dth = x[7]
        G = J3 * u + Jp * dth
        Mc = cc * (dth - N * dpsi)
        if p[P_GEN_SPIN] > 0.5:
            Qpsi = N * Mc - N * N * cg * dpsi
            Qth = -Mc
        else:
            Qpsi = N * Mc
            Qth = -Mc - cg * dth
        f1 = Q1 - (c * dpsi * G + s * J3 * v * dpsi)
        f3 = Q3 - (-s * dpsi * G + c * J3 * v * dpsi)
        fth = Qth - Jp * v * dpsi
        ddpsi = (Qpsi + G * v) / J2
        # eliminate ϑ̈ = fth/Jp − s φ̈1 − c φ̈3; Jd = Jp − J3
        Jd = Jp - J3
        g1 = f1 - s * fth
        g3 = f3 - c * fth
        m11 = a1 - Jd * s * s
        m33 = a3 - Jd * c * c
        m13 = -Jd * s * c
        det = m11 * m33 - m13 * m13
        dd1 = (m33 * g1 - m13 * g3) / det
        dd3 = (m11 * g3 - m13 * g1) / det
        ddth = fth / Jp - s * dd1 - c * dd3
        out[0] = d1
        out[1] = d3
        out[2] = dpsi
        out[3] = dth
        out[4] = dd1
        out[5] = dd3
        out[6] = ddpsi
        out[7] = ddth
    for i in range(npit):
        acc = Bp[i] * d1
        for j in range(npit):
            acc += Ap[i, j] * x[base + j]
        out[base + i] = acc
    for i in range(nyaw):
        acc = By[i] * d3
        for j in range(nyaw):
            acc += Ay[i, j] * x[base + npit + j]
        out[base + npit + i] = acc


@njit(cache=True, nogil=True)  # the GIL released: a predictive choice runs it on a worker thread beside the node
def rk4_kernel(x, h, n, m1, m3, cc, p, Ap, Bp, Cp, Dp, Ay, By, Cy, Dy, record_every, record):
    """``n`` RK4 steps of size ``h`` from ``x`` (modified in place). m1, m3: moments on the stage grid
    (2n+1 samples); cc: the coupling per step (n values), or one value held. Every ``record_every`` steps the state
    is written to the next row of ``record``. p and the radiation arrays: ``kernel_args(model)``. Compiled code
    calls it too (the predictive mode's choice: ``control/predict.py``)."""
    nx = x.shape[0]
    k1 = np.empty(nx)
    k2 = np.empty(nx)
    k3 = np.empty(nx)
    k4 = np.empty(nx)
    tmp = np.empty(nx)
    row = 0
    held = cc.shape[0] == 1
    for step in range(n):
        i0 = 2 * step
        c = cc[0] if held else cc[step]
        _rhs_kernel(x, m1[i0], m3[i0], c, p, Ap, Bp, Cp, Dp, Ay, By, Cy, Dy, k1)
        for i in range(nx):
            tmp[i] = x[i] + 0.5 * h * k1[i]
        _rhs_kernel(tmp, m1[i0 + 1], m3[i0 + 1], c, p, Ap, Bp, Cp, Dp, Ay, By, Cy, Dy, k2)
        for i in range(nx):
            tmp[i] = x[i] + 0.5 * h * k2[i]
        _rhs_kernel(tmp, m1[i0 + 1], m3[i0 + 1], c, p, Ap, Bp, Cp, Dp, Ay, By, Cy, Dy, k3)
        for i in range(nx):
            tmp[i] = x[i] + h * k3[i]
        _rhs_kernel(tmp, m1[i0 + 2], m3[i0 + 2], c, p, Ap, Bp, Cp, Dp, Ay, By, Cy, Dy, k4)
        for i in range(nx):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        if record_every > 0 and (step + 1) % record_every == 0:
            for i in range(nx):
                record[row, i] = x[i]
            row += 1
    return x


def kernel_rhs(model: GyroptoModel, x, coupling_cc, m1, m3) -> np.ndarray:
    """The compiled right-hand side at one state (for tests against ``model.rhs``)."""
    out = np.empty(model.n_states)
    _rhs_kernel(np.asarray(x, dtype=float), float(m1), float(m3), float(coupling_cc), *kernel_args(model), out)
    return out


def kernel_args(model: GyroptoModel) -> tuple:
    """The model as the compiled kernels take it: (p, Ap, Bp, Cp, Dp, Ay, By, Cy, Dy), its parameter vector and
    its two radiation realisations."""
    rp, ry = model.rad_pitch, model.rad_yaw
    return (model.params,
            np.ascontiguousarray(rp.A), np.ascontiguousarray(rp.B), np.ascontiguousarray(rp.C), float(rp.D),
            np.ascontiguousarray(ry.A), np.ascontiguousarray(ry.B), np.ascontiguousarray(ry.C), float(ry.D))


class Stepper:
    """Fixed-step RK4 for ``model`` with step ``step`` [s] (reduced so that it divides each advance).

    ``compiled=True`` runs the numba kernel; ``False`` the reference RK4 on ``model.rhs``.
    """

    def __init__(self, model: GyroptoModel, step: float = DEFAULT_STEP, compiled: bool = True):
        if not step > 0:
            raise ValueError(f"step = {step}: must be > 0")
        self.model = model
        self.step = float(step)
        self.compiled = compiled
        self._args = kernel_args(model)

    def _grid(self, t, duration):
        n = max(1, int(math.ceil(duration / self.step - 1e-9)))
        h = duration / n
        return n, h, t + 0.5 * h * np.arange(2 * n + 1)

    @staticmethod
    def _moments(excitation, tg):
        if excitation is None:
            return np.zeros_like(tg), np.zeros_like(tg)
        m1, m3 = excitation.moments(tg)
        return (np.ascontiguousarray(np.broadcast_to(m1, tg.shape), dtype=float),
                np.ascontiguousarray(np.broadcast_to(m3, tg.shape), dtype=float))

    def advance(self, t: float, x, duration: float, coupling_cc: float, excitation=None) -> np.ndarray:
        """State after ``duration`` [s] from state ``x`` at time ``t`` [s], coupling ``coupling_cc`` [N m s]
        held constant, excitation moments from ``excitation.moments(t_array)`` (None: no waves)."""
        return self.run(t, x, duration, coupling_cc, excitation, record_every=0)[1]

    def run(self, t, x, duration, coupling_cc, excitation=None, record_every=0):
        """Like ``advance``; also returns the states after every ``record_every`` steps:
        ``(records (m, n_states), x_end, h)``. ``coupling_cc`` [N m s]: one value held, or one per step (an array
        of as many values as the advance has steps: ``ceil(duration / step)``)."""
        x = np.array(x, dtype=float)
        if x.shape != (self.model.n_states,):
            raise ValueError(f"state has shape {x.shape}, the model has {self.model.n_states} states")
        n, h, tg = self._grid(t, duration)
        m1, m3 = self._moments(excitation, tg)
        nrec = n // record_every if record_every > 0 else 0
        record = np.empty((nrec, x.size))
        cc = np.ascontiguousarray(coupling_cc, dtype=float).reshape(-1)
        if cc.size not in (1, n):
            raise ValueError(f"{cc.size} coupling values for an advance of {n} steps")
        if self.compiled:
            rk4_kernel(x, h, n, m1, m3, cc, *self._args, int(record_every), record)
        else:
            rhs = self.model.rhs
            row = 0
            for i in range(n):
                j = 2 * i
                ti = tg[j]
                c = cc[0] if cc.size == 1 else cc[i]
                k1 = rhs(ti, x, c, m1[j], m3[j])
                k2 = rhs(ti + h / 2, x + h / 2 * k1, c, m1[j + 1], m3[j + 1])
                k3 = rhs(ti + h / 2, x + h / 2 * k2, c, m1[j + 1], m3[j + 1])
                k4 = rhs(ti + h, x + h * k3, c, m1[j + 2], m3[j + 2])
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                if record_every > 0 and (i + 1) % record_every == 0:
                    record[row] = x
                    row += 1
        return record, x, h

    def stage_times(self, t: float, duration: float) -> np.ndarray:
        """The times [s] at which an advance of ``duration`` from ``t`` asks for the excitation's moments."""
        return self._grid(t, duration)[2]
