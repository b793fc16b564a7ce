#!/usr/bin/env python3
"""Fit passive rational radiation kernels to the BEM table and write them into ``config/hydro.yaml``.

For heave and surge (body coordinates, before the a² of the lever) fit

    K(s) = P(s) / Q(s),   P(s) = s (p0 + p1 s + … + p_{n−2} s^{n−2}),   Q(s) monic of degree n,

to K(iω) = B(ω) + iω(A(ω) − A∞) on the BEM frequencies. Q is a product of quadratic factors
s² + 2ζω_k s + ω_k² (plus s + σ for odd n) with ζ, ω_k, σ > 0 through exponentials, so every fit is stable;
P(0) = 0 so K(0) = 0; passivity Re K(iω) ≥ 0 is imposed by a penalty on a dense grid and then checked
exactly (``hydro.passivity_crossings``). Start: a Sanathanan–Koerner linear iteration; then nonlinear
least squares (scipy). The realisation is the controllable canonical form.

Usage (repository root)::

    .venv/bin/python scripts/fit_radiation.py                     # orders from config/hydro.yaml
    .venv/bin/python scripts/fit_radiation.py --order-heave 3 --order-surge 4 --dry-run

The error reported is max_ω |K_fit − K_bem| / max_ω |K_bem| over the BEM grid ("max rel") and the
RMS of the same ratio; the passivity margin is min Re K_fit / max B_bem on ω ∈ [1e-3, 1e4] rad/s.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gyropto_ros.model.hydro import BemData, RadiationStateSpace, is_passive, passivity_crossings  # noqa: E402

DENSE = np.geomspace(1e-3, 1e4, 4000)
MARGIN = 1e-4  # the penalty asks Re K >= MARGIN·|K| on DENSE, so the exact check has room


def unpack(theta, n, w_ref):
    """Denominator (ascending coefficients) and numerator (ascending, with the s factor) from parameters."""
    nq = n // 2
    q = np.array([1.0])
    k = 0
    for _ in range(nq):
        zeta, wk = np.exp(theta[k]), w_ref * np.exp(theta[k + 1])
        q = np.convolve(q, [wk * wk, 2 * zeta * wk, 1.0])
        k += 2
    if n % 2:
        q = np.convolve(q, [w_ref * np.exp(theta[k]), 1.0])
        k += 1
    p = np.concatenate(([0.0], theta[k:]))  # p(s) = s (p0 + p1 s + …)
    return q, p


def evaluate(q, p, omega):
    s = 1j * np.asarray(omega)
    return np.polynomial.polynomial.polyval(s, p) / np.polynomial.polynomial.polyval(s, q)


def initial_guess(omega, k, n, w_ref):
    """Sanathanan–Koerner iteration for P/Q with P(0) = 0, then stable poles mapped to parameters."""
    s = 1j * omega
    q = np.zeros(n + 1)
    q[-1] = 1.0
    weight = np.ones_like(omega)
    for _ in range(30):
        # unknowns: q0..q_{n-1}, p1..p_{n-1};  P(s) − K Q(s) = K s^n
        cols = [-k * s ** j for j in range(n)] + [s ** j for j in range(1, n)]
        M = np.array(cols).T / weight[:, None]
        rhs = k * s ** n / weight
        Mr = np.vstack([M.real, M.imag])
        rr = np.concatenate([rhs.real, rhs.imag])
        sol, *_ = np.linalg.lstsq(Mr, rr, rcond=None)
        q = np.concatenate((sol[:n], [1.0]))
        weight = np.abs(np.polynomial.polynomial.polyval(s, q))
    poles = np.polynomial.polynomial.polyroots(q)
    poles = np.where(poles.real > 0, -poles.conj(), poles)  # reflect unstable poles
    poles = np.where(np.abs(poles.real) < 1e-3 * w_ref, poles - 1e-2 * w_ref, poles)
    # pair complex poles, then real ones
    cplx = sorted([p for p in poles if p.imag > 1e-9 * w_ref], key=lambda p: abs(p))
    real = sorted([p.real for p in poles if abs(p.imag) <= 1e-9 * w_ref])
    theta = []
    quads = []
    for p in cplx:
        quads.append((abs(p), -p.real / abs(p)))
    while len(quads) < n // 2 and len(real) >= 2:
        r1, r2 = real.pop(0), real.pop(0)
        wk = np.sqrt(r1 * r2)
        quads.append((wk, -(r1 + r2) / (2 * wk)))
    while len(quads) < n // 2:
        quads.append((w_ref, 0.5))
    for wk, zeta in quads[: n // 2]:
        theta += [np.log(max(zeta, 1e-3)), np.log(wk / w_ref)]
    if n % 2:
        sigma = -real[0] if real else w_ref
        theta.append(np.log(max(sigma, 1e-3) / w_ref))
    theta = np.array(theta)
    qq, _ = unpack(np.concatenate((theta, np.zeros(n - 1))), n, w_ref)
    # numerator by linear least squares for that denominator
    den = np.polynomial.polynomial.polyval(s, qq)
    cols = np.array([s ** j / den for j in range(1, n)]).T
    Mr = np.vstack([cols.real, cols.imag])
    pr, *_ = np.linalg.lstsq(Mr, np.concatenate([k.real, k.imag]), rcond=None)
    return np.concatenate((theta, pr))


def fit(omega, k, n, floor, penalty=30.0):
    """Weighted fit: each residual is divided by |K_bem(ω)| + floor·max|K_bem| (Re part by |B| + …), so
    a small ``floor`` fits the damping well where it is small (the wave band's low end) and a large one
    minimises the absolute error."""
    w_ref = float(omega[np.argmax(np.abs(k))])
    scale = float(np.max(np.abs(k)))
    theta0 = initial_guess(omega, k, n, w_ref)
    w_imag = 1.0 / (np.abs(k) + floor * scale)
    w_real = 1.0 / (np.abs(k.real) + floor * scale)

    def residuals(theta):
        q, p = unpack(theta, n, w_ref)
        e = evaluate(q, p, omega) - k
        dense = evaluate(q, p, DENSE)
        # relative to the local size of K, so a sign change far out in the tails counts as much as one in band
        neg = np.minimum(dense.real / (np.abs(dense) + 1e-12 * scale) - MARGIN, 0.0)
        return np.concatenate([e.real * w_real, e.imag * w_imag, penalty * neg])

    for _ in range(4):  # raise the passivity penalty until the exact check passes
        best = least_squares(residuals, theta0, method="lm", max_nfev=20000, xtol=1e-14, ftol=1e-14)
        q, p = unpack(best.x, n, w_ref)
        if is_passive(realise(q, p)):
            return q, p
        penalty *= 10.0
    raise SystemExit(f"order {n}: no passive fit found (last penalty {penalty / 10:g})")


def realise(q, p) -> RadiationStateSpace:
    """Controllable canonical form of P/Q (ascending coefficients, Q monic of degree n, deg P < n)."""
    n = q.size - 1
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -q[:-1]
    B = np.zeros(n)
    B[-1] = 1.0
    C = np.zeros(n)
    C[: p.size] = p[:n]
    return balance(A, B, C)


def balance(A, B, C) -> RadiationStateSpace:
    """Balanced realisation (equal, diagonal Gramians): well-scaled states for the integrator."""
    from scipy.linalg import cholesky, solve_continuous_lyapunov, svd

    wc = solve_continuous_lyapunov(A, -np.outer(B, B))
    wo = solve_continuous_lyapunov(A.T, -np.outer(C, C))
    lc = cholesky(wc, lower=True)
    lo = cholesky(wo, lower=True)
    u, sig, vt = svd(lo.T @ lc)
    t = np.diag(sig ** -0.5) @ u.T @ lo.T  # x_b = t x
    t_inv = lc @ vt.T @ np.diag(sig ** -0.5)
    return RadiationStateSpace(t @ A @ t_inv, t @ B, C @ t_inv, 0.0)


def fit_errors(ss, omega, k):
    e = np.abs(ss.transfer(omega) - k) / np.max(np.abs(k))
    margin = float(np.min(ss.transfer(DENSE).real) / np.max(k.real))
    return float(np.max(e)), float(np.sqrt(np.mean(e ** 2))), margin


def band_error(ss, omega, k, band=(1.0, 8.0), significant=0.05):
    """Largest |B_fit − B_bem| / B_bem on ``band`` [rad/s] where B_bem > ``significant``·max B_bem."""
    sel = (omega >= band[0]) & (omega <= band[1]) & (k.real > significant * k.real.max())
    return float(np.max(np.abs(ss.transfer(omega[sel]).real - k.real[sel]) / k.real[sel]))


def yaml_block(name, ss, order, floor, errors, b_error, indent="  "):
    mx, rms, margin = errors
    rows = ",\n".join(f"{indent}     [{', '.join(f'{v:.17g}' for v in row)}]" for row in ss.A)
    poles = ", ".join(f"{p:.4g}" for p in np.linalg.eigvals(ss.A))
    return (f"{indent}{name}:\n"
            f"{indent}  order: {order}\n"
            f"{indent}  weight_floor: {floor:g}  # residual weight 1/(|K| + floor·max|K|), scripts/fit_radiation.py\n"
            f"{indent}  # fit error vs BEM: max {100 * mx:.2f} %, rms {100 * rms:.2f} % of max|K|; damping B within "
            f"{100 * b_error:.1f} % on 1-8 rad/s (B > 5 % of max);\n"
            f"{indent}  # passive (exact check); min Re K / max B on 1e-3..1e4 rad/s = {margin:.2e}\n"
            f"{indent}  # poles [1/s]: {poles}\n"
            f"{indent}  A: [\n{rows}]\n"
            f"{indent}  B: [{', '.join(f'{v:.17g}' for v in ss.B)}]\n"
            f"{indent}  C: [{', '.join(f'{v:.17g}' for v in ss.C)}]\n"
            f"{indent}  D: {ss.D:.17g}\n")


def main(argv=None):
    import yaml

    path = Path(os.environ.get("GYROPTO_CONFIG_DIR", ROOT / "config")) / "hydro.yaml"
    text = path.read_text(encoding="utf-8")
    cfg = yaml.safe_load(text)
    rad = cfg.get("radiation", {})
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--order-heave", type=int, default=int(rad.get("heave", {}).get("order", 3)))
    ap.add_argument("--order-surge", type=int, default=int(rad.get("surge", {}).get("order", 4)))
    ap.add_argument("--dry-run", action="store_true", help="print, do not write config/hydro.yaml")
    args = ap.parse_args(argv)
    bem = BemData.load(path.parent / cfg["bem_file"])
    blocks = []
    for dof, order in (("heave", args.order_heave), ("surge", args.order_surge)):
        k = bem.radiation_kernel(dof)
        floor = float(rad.get(dof, {}).get("weight_floor", 0.1))
        q, p = fit(bem.omega, k, order, floor)
        ss = realise(q, p)
        errors = fit_errors(ss, bem.omega, k)
        crossings = passivity_crossings(ss)
        print(f"{dof}: order {order}, floor {floor}, max err {100 * errors[0]:.2f} %, rms {100 * errors[1]:.2f} %, "
              f"band B err {100 * band_error(ss, bem.omega, k):.1f} %, "
              f"passivity margin {errors[2]:.2e}, crossings {crossings}, passive {is_passive(ss)}, "
              f"poles {np.linalg.eigvals(ss.A)}")
        blocks.append(yaml_block(dof, ss, order, floor, errors, band_error(ss, bem.omega, k)))
    block = "radiation:  # made by scripts/fit_radiation.py; body coordinates: rate [m/s] -> force [N]\n" + \
        "".join(blocks)
    new, count = re.subn(r"^radiation:.*?(?=^\S|\Z)", block, text, flags=re.S | re.M)
    if count != 1:
        raise SystemExit(f"{path}: no top-level 'radiation:' section to replace")
    if args.dry_run:
        print(block)
    else:
        path.write_text(new, encoding="utf-8")
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
