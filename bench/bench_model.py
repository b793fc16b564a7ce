#!/usr/bin/env python3
"""Real-time factor of the 4-DOF GyroPTO model (batch ``simulate``, compiled RK4 kernel) on one core.

A JONSWAP sea (preset ``jonswap_default``: Hs 0.1 m, Tp 2 s, γ 3.3, 256 components), 600 s at the default
step (1 ms RK4 steps, 5 ms control period), BEM hydrodynamics with their radiation states. Two figures:

- ``rtf_model``: the model alone, the excitation moments tabulated beforehand on the 5 ms control grid
  (``TabulatedExcitation``, cubic; what the simulator node does with the η stream) and interpolated on the
  RK4 stage grid;
- ``rtf_end_to_end``: including the spectral synthesis of the moments on the stage grid
  (``SpectralExcitation``, 256 components × 2 samples per step).

Prints one JSON line, then a table. ``--duration 5`` is a quick smoke run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _procs  # noqa: E402

if __name__ == "__main__":  # run as a script: one thread each for numpy's BLAS and numba, before they load
    _procs.one_core()

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's gyropto_ros first

import numpy as np  # noqa: E402

from gyropto_ros.model import (  # noqa: E402
    DEFAULT_STEP,
    SpectralExcitation,
    TabulatedExcitation,
    build_plant,
    simulate,
)
from gyropto_ros.waves import load_sea_state  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--duration", type=float, default=600.0, help="simulated time [s]")
    p.add_argument("--preset", default="jonswap_default")
    p.add_argument("--repeat", type=int, default=3, help="best of N")
    args = p.parse_args(argv)

    plant = build_plant(dof=4)
    hydro, model = plant.hydro, plant.model
    sea = load_sea_state(args.preset)
    x0 = model.initial_state(ring=3.5, ring_speed=-sea.peak_frequency)
    spectral = SpectralExcitation(hydro, sea)
    simulate(model, spectral, 0.1, x0=x0)  # compile the kernel (cached on disk afterwards)

    cp = 0.005
    t_grid = cp * np.arange(int(round(args.duration / cp)) + 1)
    best = {"table": np.inf, "model": np.inf, "end_to_end": np.inf}
    result = None
    for _ in range(max(1, args.repeat)):
        t0 = time.perf_counter()
        table = TabulatedExcitation(t_grid, *spectral.moments(t_grid))
        best["table"] = min(best["table"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        result = simulate(model, table, args.duration, control_period=cp, x0=x0)
        best["model"] = min(best["model"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        simulate(model, spectral, args.duration, control_period=cp, x0=x0)
        best["end_to_end"] = min(best["end_to_end"], time.perf_counter() - t0)
    ring = np.abs(np.mean(result.ring_speed[result.t > args.duration / 2]))
    out = {
        "benchmark": "bench_model",
        "preset": args.preset,
        "duration_s": args.duration,
        "step_s": DEFAULT_STEP,
        "control_period_s": cp,
        "n_states": model.n_states,
        "n_components": int(sea.omega.size),
        "model_seconds": best["model"],
        "rtf_model": args.duration / best["model"],
        "table_seconds": best["table"],
        "end_to_end_seconds": best["end_to_end"],
        "rtf_end_to_end": args.duration / best["end_to_end"],
        "ring_speed_mean_second_half": float(ring),
        "machine": f"{platform.machine()} {platform.python_version()} {os.cpu_count()} cpus",
        "date": time.strftime("%Y-%m-%d"),
    }
    print(json.dumps(out))
    print(f"{'what':<44} {'seconds':>9} {'real-time factor':>17}")
    print(f"{'4-DOF model, tabulated moments':<44} {best['model']:9.3f} {out['rtf_model']:16.0f}x")
    print(f"{'moment table on the 5 ms grid':<44} {best['table']:9.3f}")
    print(f"{'end to end, spectral moments on stage grid':<44} {best['end_to_end']:9.3f} "
          f"{out['rtf_end_to_end']:16.0f}x")
    print(f"(goal: rtf_model >= 1000x; {args.duration:g} s of {args.preset}, {model.n_states} states, "
          f"{sea.omega.size} components)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
