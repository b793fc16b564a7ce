#!/usr/bin/env python3
"""Scan the seed calibration (docs/model.md §9): generator c_g, the second amplitude A2 of the
two-harmonic sea and the initial ring phase ψ(0), judging each combination on the three seed targets:

1. harmonic T = 2 s, η0 = 0.1 m, 3-DOF, 200 s: ring 3.14 ± 0.02, flywheel 70.82 ± 0.5 rad/s (last 60 s),
   power ripple < 5 %;
2. two-harmonic, 3-DOF, 300 s: sync lost at 50 ± 15 s, flywheel running down;
3. two-harmonic, 4-DOF, c_c = 0.052, 300 s: sync kept, positive mean power.

Prints one row per combination (JSON lines with --json). The chosen values go to config/gyropto.yaml
(generator_cg, calibration.initial_ring) and config/sea_states.yaml (two_harmonic A2) by hand.

    python scripts/calibrate_seed.py --cg 7.6e-4 8.0e-4 8.4e-4 --a2 0.06 0.08 0.10 --ring 3.5
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's gyropto_ros first

from gyropto_ros.jobs.reproduce import check_targets, seed_run, seed_sea, summarize  # noqa: E402
from gyropto_ros.model import SpectralExcitation, load_device, load_hydrodynamics  # noqa: E402
from gyropto_ros.waves import Sea  # noqa: E402


def with_second_amplitude(sea: Sea, a2: float) -> Sea:
    amplitude = sea.amplitude.copy()
    amplitude[1] = a2
    return Sea(sea.omega, amplitude, sea.phase, sea.ramp_duration, sea.peak_frequency, f"{sea.name} A2={a2:g}")


def evaluate(device, hydro, a2: float, ring: float, speed: float) -> dict:
    harmonic = seed_sea("harmonic", device)
    two = with_second_amplitude(seed_sea("two_harmonic", device), a2)
    row = {"generator_cg": device.generator_cg, "a2": a2, "initial_ring": ring, "initial_ring_speed": speed}
    ok = True
    for name, dof, sea, duration in (("3dof_harmonic", 3, harmonic, 200.0), ("3dof_two_harmonic", 3, two, 300.0),
                                     ("4dof_two_harmonic", 4, two, 300.0)):
        r = seed_run(dof, sea, duration, device, hydro, SpectralExcitation(hydro, sea), ring, speed)
        s = summarize(r, sea.peak_frequency)
        checks = check_targets(name, s)
        ok &= all(c for _, c in checks)
        row[name] = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in s.items()
                     if k in ("ring_speed_mean", "flywheel_speed_mean", "power_mean", "power_ripple", "sync_lost_at")}
    row["all_targets"] = ok
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cg", type=float, nargs="+", default=[7.6e-4, 7.8e-4, 8.0e-4, 8.2e-4])
    p.add_argument("--a2", type=float, nargs="+", default=[0.06, 0.08, 0.10])
    p.add_argument("--ring", type=float, nargs="+", default=[3.5])
    p.add_argument("--speed", type=float, default=-1.0, help="ψ̇(0) in units of ω0")
    p.add_argument("--json", action="store_true", help="JSON lines instead of a table")
    args = p.parse_args(argv)
    base = load_device()
    hydro = load_hydrodynamics(base)
    if not args.json:
        print("c_g        A2    psi0 | 3dof harm ring/fly/ripple | 3dof two lost | 4dof two lost/power | all")
    for cg in args.cg:
        device = replace(base, generator_cg=cg)
        for a2 in args.a2:
            for ring in args.ring:
                row = evaluate(device, hydro, a2, ring, args.speed)
                if args.json:
                    print(json.dumps(row), flush=True)
                    continue
                h, t3, t4 = row["3dof_harmonic"], row["3dof_two_harmonic"], row["4dof_two_harmonic"]
                print(f"{cg:.3e} {a2:5.3f} {ring:5.2f} | {h['ring_speed_mean']:.3f} {h['flywheel_speed_mean']:6.2f} "
                      f"{100 * h['power_ripple']:4.1f}% | {t3['sync_lost_at']} | {t4['sync_lost_at']} "
                      f"{t4['power_mean']:.2f} W | {row['all_targets']}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
