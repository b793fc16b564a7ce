#!/usr/bin/env python3
"""Compute time of the pure controller per measurement (``Controller.on_measurement``), one core.

The stream is the 4-DOF model in a JONSWAP sea (Hs 0.5 m, Tp 1.8 s, γ 3.3, seed 11: a sea
where the law moves c_c) run at fixed c_c = 0.01 (it keeps sync there), 200 Hz for ``--duration`` s,
its encoder angles through the simulator's sensor model (4096 counts/rev + 1e-4 rad noise); the controller's
command is fed back as the next sample's ``cc_applied``, so the law's moves make the estimator's
discretisation cache miss as they do live. Each call is timed with ``perf_counter_ns``; reported: p50,
p99, max [µs], and the p99 of the calls whose c_c changed (cache misses). Goal: p99 ≤ 200 µs.

Prints one JSON line, then a table. ``--duration 2`` is a quick smoke run.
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

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's gyropto_ros first

GOAL_P99_US = 200.0


def measurement_stream(duration: float):
    from gyropto_ros.model import SpectralExcitation, build_plant, simulate
    from gyropto_ros.model.sensors import SensorConfig, SensorModel
    from gyropto_ros.waves import jonswap

    plant = build_plant(dof=4)
    model = plant.model
    sea = jonswap(0.5, 1.8, 3.3, 11, ramp_duration=10.0)
    excitation = SpectralExcitation(plant.hydro, sea).tabulate(0.0, duration + 1.0, 0.01)
    x0 = model.initial_state(ring=3.5, ring_speed=-sea.peak_frequency)
    r = simulate(model, excitation, duration, 0.005, coupling_cc=0.01, x0=x0)
    sensors = SensorModel(SensorConfig((4096,) * 5, (1e-4,) * 5, (0.0,) * 5, 1))
    return r.t, np.array([sensors.measure(p, v)[0] for p, v in zip(r.positions, r.velocities, strict=True)])


def bench(duration: float) -> dict:
    from gyropto_ros.control import Controller, load_controller_config

    t, z = measurement_stream(duration)
    ctrl = Controller(load_controller_config())
    times = np.empty(len(t))
    changed = np.zeros(len(t), bool)
    cc = ctrl.command
    for k in range(len(t)):
        before = cc
        t0 = time.perf_counter_ns()
        cc = ctrl.on_measurement(t[k], z[k], cc).coupling_cc
        times[k] = (time.perf_counter_ns() - t0) * 1e-3
        changed[k] = cc != before
    warm = len(t) // 10  # skip the first 10 % (start-up, import warm-up)
    steady = times[warm:]
    miss = times[warm:][changed[warm:]]
    return {
        "what": "controller compute per measurement (Controller.on_measurement)",
        "measurements": int(len(t)),
        "p50_us": float(np.percentile(steady, 50)),
        "p99_us": float(np.percentile(steady, 99)),
        "max_us": float(steady.max()),
        "p99_us_cc_changed": float(np.percentile(miss, 99)) if miss.size else float("nan"),
        "fraction_cc_changed": float(changed[warm:].mean()),
        "load_average_1min": os.getloadavg()[0],
        "goal_p99_us": GOAL_P99_US,
        "meets_goal": bool(np.percentile(steady, 99) <= GOAL_P99_US),
        "python": platform.python_version(),
        "machine": platform.machine(),
        "date": time.strftime("%Y-%m-%d"),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=120.0, help="seconds of 200 Hz measurements (default 120)")
    args = p.parse_args(argv)
    res = bench(args.duration)
    print(json.dumps(res))
    print("| what | p50 µs | p99 µs | max µs | p99 µs (c_c changed) | goal |")
    print("|---|---|---|---|---|---|")
    print(f"| {res['what']} | {res['p50_us']:.0f} | {res['p99_us']:.0f} | {res['max_us']:.0f} | "
          f"{res['p99_us_cc_changed']:.0f} | p99 ≤ {GOAL_P99_US:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
