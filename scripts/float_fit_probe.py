"""Offline fits of the float's equations on one batch run: how well J1 alone (with a given Jp) and J1 and Jp
together come out, from the encoder angles as the sensor model measures them and from the exact states.

    python scripts/float_fit_probe.py [--float 0.8] [--flywheel 1.0] [--given-jp 1.0 0.8333] \\
        [--sea 0.45 1.95 1] [--duration 120] [--window 1]

The run: the batch twin at a fixed c_c (0.01 N m s) on a tuning sea, the simulated device's float inertia ×
``--float`` and Jp × ``--flywheel``. The fits use the configured device's hydrodynamics, the sea's elevation
through the model's impulse response (``ElevationExcitation``) and the float's equations integrated over windows
of ``--window`` s (docs/control.md §2, "The float identified"):

    J1 · Δφ̇1 + Jp · Δ[sinψ (u + ϑ̇)] = −K1 ∫φ1 − ∫r1 + ∫M1 − A33∞ Δφ̇1 + Jd Δ[sinψ u]

and the same about the vertical axis with cosψ. "J1 alone" takes Jp = the configured × each ``--given-jp``
factor (1/1.2 = 0.8333: what the flywheel's identification gives when the coupling driver applies 1.2 × its
command); "J1 and Jp" fits both. The rates at the windows' ends are central differences over 2 samples each
side of the angles (as the sensor model measures them: quantised, with its noise; or exact), as
``control/identify_float.py`` takes them. Prints a table and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.linalg import expm

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gyropto_ros.jobs import evaluate  # noqa: E402
from gyropto_ros.model import ElevationExcitation  # noqa: E402
from gyropto_ros.model.sensors import SensorConfig, SensorModel  # noqa: E402

HALF_SPAN = 2  # samples each side of a central difference (control/identify.py)
SETTLE = 20.0  # [s] left out at the start (the seed state's transient, the radiation states from zero)


def radiation_output(radiation, rates, h):
    """C·x of the radiation states driven by the interval mean ``rates`` (exact zero-order-hold steps of h)."""
    n = radiation.n
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n] = radiation.A * h, radiation.B * h
    e = expm(m)
    phi, gamma = e[:n, :n], e[:n, n]
    x, out = np.zeros(n), np.zeros(len(rates) + 1)
    for k, v in enumerate(rates):
        x = phi @ x + gamma * v
        out[k + 1] = radiation.C @ x
    return out


def rows(model, t, angles, m1, m3, window):
    """Per window and axis: (Δφ̇, Δ[lever (u + ϑ̇)], right-hand side without the Jp term) and the lever term
    Δ[lever · u] for Jd (``model``: the configured device's)."""
    h = t[1] - t[0]
    k = 2 * HALF_SPAN
    rate = np.full_like(angles, np.nan)
    rate[HALF_SPAN:-HALF_SPAN] = (angles[k:] - angles[:-k]) / (t[k:] - t[:-k])[:, None]
    mean_rates = np.diff(angles, axis=0) / h
    hydro, device = model.hydro, model.device
    psi = angles[:, 2]
    u = rate[:, 0] * np.sin(psi) + rate[:, 1] * np.cos(psi)
    spin = rate[:, 4] + u
    edges = np.arange(int(SETTLE / h), len(t) - HALF_SPAN, int(round(window / h)))
    a, b = edges[:-1], edges[1:]
    out = []
    for axis, (stiffness, added, rad, moment, lever) in enumerate((
            (hydro.stiffness_pitch, hydro.added_mass_pitch, model.rad_pitch, m1, np.sin(psi)),
            (hydro.stiffness_yaw, hydro.added_mass_yaw, model.rad_yaw, m3, np.cos(psi)))):
        force = -stiffness * angles[:, axis] - radiation_output(rad, mean_rates[:, axis], h) + moment
        area = np.concatenate(([0.0], np.cumsum(0.5 * (force[1:] + force[:-1]) * h)))
        area -= rad.D * (angles[:, axis] - angles[0, axis])
        x = rate[b, axis] - rate[a, axis]
        z = lever[b] * spin[b] - lever[a] * spin[a]
        y = area[b] - area[a] - added * x + device.inertia_flywheel_diametral * (lever[b] * u[b] - lever[a] * u[a])
        out.append((x, z, y))
    return [np.concatenate(c) for c in zip(*out, strict=True)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--float", dest="float_factor", type=float, default=0.8)
    p.add_argument("--flywheel", type=float, default=1.0)
    p.add_argument("--given-jp", type=float, nargs="+", default=[1.0, 1 / 1.2])
    p.add_argument("--sea", nargs=3, type=float, default=[0.45, 1.95, 1])
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--window", type=float, default=1.0)
    args = p.parse_args(argv)
    sea = evaluate.Sea(args.sea[0], args.sea[1], int(args.sea[2]))
    case = evaluate.Mismatch("probe", inertia_float_lever=args.float_factor, inertia_flywheel_polar=args.flywheel)
    result, spectrum, _ = evaluate.simulate_run(evaluate.Run(sea, case, "fixed", 0.01, duration=args.duration))
    configured, sim = evaluate.assemble(())
    model = configured.model
    t = result.t
    exact = np.unwrap(result.model.joint_positions(result.states), axis=0)
    s = sim.sensor
    sensors = SensorModel(SensorConfig(s.encoder_counts, s.position_noise, s.velocity_noise, sea.seed))
    positions = result.model.joint_positions(result.states)
    measured = np.unwrap(np.array([sensors.measure(q, np.zeros(5))[0] for q in positions]), axis=0)
    excitation = ElevationExcitation(model.hydro)
    dt = excitation.sample_period
    stamps = dt * np.arange(-int(10.0 / dt), int((t[-1] + 10.0) / dt))
    m1, m3 = excitation.table(stamps, spectrum.elevation(stamps)).moments(t)
    truth = {"J1": float(result.model.device.inertia_float), "Jp": float(result.model.device.inertia_flywheel_polar)}
    jp0 = float(model.device.inertia_flywheel_polar)
    table = []
    for angles_name, angles in (("measured", measured), ("exact", exact)):
        x, z, y = rows(model, t, angles, m1, m3, args.window)
        for g in args.given_jp:
            j1 = float(x @ (y - g * jp0 * z) / (x @ x))
            table.append({"angles": angles_name, "fit": f"J1 alone, Jp = {g:.4g} x configured", "J1": j1,
                          "Jp": g * jp0})
        (j1, jp), *_ = np.linalg.lstsq(np.column_stack([x, z]), y, rcond=None)
        table.append({"angles": angles_name, "fit": "J1 and Jp", "J1": float(j1), "Jp": float(jp),
                      "regressor_correlation": float(np.corrcoef(x, z)[0, 1])})
    print(f"simulated: J1 {truth['J1']:.2f} kg m², Jp {truth['Jp']:.4f} kg m² (sea Hs {sea.hs} Tp {sea.tp} seed "
          f"{sea.seed}, {args.duration:g} s, windows {args.window:g} s)")
    print("| angles | fit | J1 [kg m²] (error) | Jp [kg m²] (error) |")
    print("|---|---|---|---|")
    for r in table:
        e1, ep = r["J1"] / truth["J1"] - 1.0, r["Jp"] / truth["Jp"] - 1.0
        print(f"| {r['angles']} | {r['fit']} | {r['J1']:.2f} ({100 * e1:+.1f} %) | {r['Jp']:.4f} ({100 * ep:+.1f} %) |")
    print(json.dumps({"script": "float_fit_probe", "truth": truth, "sea": [sea.hs, sea.tp, sea.seed],
                      "float": args.float_factor, "flywheel": args.flywheel, "window": args.window, "rows": table}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
