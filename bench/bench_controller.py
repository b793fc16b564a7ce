#!/usr/bin/env python3
"""Compute time of the pure controller per measurement (``Controller.on_measurement``), one core.

The stream is the 4-DOF model in a JONSWAP sea (Hs 0.5 m, Tp 1.8 s, γ 3.3, seed 11: a sea
where the law moves c_c) run at fixed c_c = 0.01 (it keeps sync there), 200 Hz for ``--duration`` s,
its encoder angles through the simulator's sensor model (4096 counts/rev + 1e-4 rad noise); the controller's
command is fed back as the next sample's ``cc_applied``, so the law's moves make the estimator's
discretisation cache miss as they do live. Each call is timed with ``perf_counter_ns``; reported: p50,
p99, max [µs], and the p99 of the calls whose c_c changed (cache misses). Goal: p99 ≤ 200 µs.

``--predictive`` also runs the law's predictive mode (``law_plan_every`` 4 s, its model of the configured device,
the sea's elevation 20 s ahead on a 50 Hz grid, the sea's ω0 given) on the same stream, after the law alone as
the baseline of the same run. As in the node on a rig, its choices are evaluated on a worker thread
(``law_plan_delay`` as configured, 0.25 s; not waited for). Unpaced, the stream runs ~50 times faster than real
time, so most calls meet a choice under way (on the rig ~3 % do: 0.1 s of every 4 s), and the choices, short of
the GIL, take seconds: a bound on what the worker costs the measurement path. The calls during a choice are also
reported apart; the choices' own wall time is reported, and how many were late (most, unpaced: they take effect
when done).

``--paced`` runs the stream at its real time (200 Hz; between calls the main thread sleeps, as a node waits for
its next message): the rig's share of calls during a choice and the choices' real wall time, but every call then
starts on a core that has just been idle, which on this VM costs more than the call itself (docs/benchmarks.md).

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
    measured = np.array([sensors.measure(p, v)[0] for p, v in zip(r.positions, r.velocities, strict=True)])
    return r.t, measured, sea, model


class TimedExecutor:
    """A one-thread pool that keeps each job's (start, end) [perf_counter s]."""

    def __init__(self):
        from concurrent.futures import ThreadPoolExecutor

        self.pool, self.spans = ThreadPoolExecutor(max_workers=1), []

    def submit(self, fn, arg):
        def timed(a):
            started = time.perf_counter()
            try:
                return fn(a)
            finally:
                self.spans.append((started, time.perf_counter()))

        return self.pool.submit(timed, arg)


def bench(duration: float, predictive: bool = False, stream=None, paced: bool = False) -> dict:
    from gyropto_ros.control import Controller, load_controller_config

    t, z, sea, model = stream or measurement_stream(duration)
    config = load_controller_config()
    eta, executor = None, None
    if predictive:
        config = config.replace(law_plan_every=4.0,
                                law_plan_peak_frequency=float(sea.peak_frequency))
        eta = sea.elevation(0.02 * np.arange(int((duration + 20.0) / 0.02) + 1))
        executor = TimedExecutor()
    ctrl = Controller(config, plan_model=model if predictive else None, plan_executor=executor, plan_wait=False)
    times = np.empty(len(t))
    calls = np.empty((len(t), 2))  # (start, end) [perf_counter s]
    changed = np.zeros(len(t), bool)
    cc = ctrl.command
    sent = 0
    origin = time.perf_counter() + 0.01
    for k in range(len(t)):
        if paced:  # the measurement arrives at its time
            while (wait := origin + t[k] - time.perf_counter()) > 0.0:
                time.sleep(wait)  # as a node waits for its next message: the GIL released, the core idle
        if predictive:  # the preview arrives between measurements (its own callback), outside the timing
            while sent < len(eta) and sent * 0.02 <= t[k] + 20.0:
                ctrl.on_wave_sample(sent * 0.02, float(eta[sent]))
                sent += 1
        before = cc
        t0 = time.perf_counter_ns()
        cc = ctrl.on_measurement(t[k], z[k], cc).coupling_cc
        t1 = time.perf_counter_ns()
        times[k] = (t1 - t0) * 1e-3
        calls[k] = t0 * 1e-9, t1 * 1e-9
        changed[k] = cc != before
    if executor is not None:
        executor.pool.shutdown(wait=True)  # a choice under way is finished and timed
    warm = len(t) // 10  # skip the first 10 % (start-up, import warm-up)
    during = np.zeros(len(t), bool)
    spans = np.array(executor.spans if executor else []).reshape(-1, 2)
    for start, end in spans:
        during |= (calls[:, 1] > start) & (calls[:, 0] < end)
    steady = times[warm:]
    miss = times[warm:][changed[warm:]]
    concurrent = times[warm:][during[warm:]]
    choice_ms = (spans[:, 1] - spans[:, 0]) * 1e3
    return {
        "what": "controller compute per measurement (Controller.on_measurement)" + (
            ", predictive mode (choices on a worker thread)" if predictive else ""),
        "paced": paced,
        "choices": int(len(spans)),
        "choices_late": int(ctrl.planner.late) if predictive else 0,
        "choice_p50_ms": float(np.percentile(choice_ms, 50)) if len(spans) else float("nan"),
        "choice_max_ms": float(choice_ms.max()) if len(spans) else float("nan"),
        "measurements": int(len(t)),
        "p50_us": float(np.percentile(steady, 50)),
        "p99_us": float(np.percentile(steady, 99)),
        "max_us": float(steady.max()),
        "p99_us_cc_changed": float(np.percentile(miss, 99)) if miss.size else float("nan"),
        "fraction_during_choice": float(during[warm:].mean()),
        "p99_us_during_choice": float(np.percentile(concurrent, 99)) if concurrent.size else float("nan"),
        "p99_us_outside_choices": float(np.percentile(times[warm:][~during[warm:]], 99)) if (
            ~during[warm:]).any() else float("nan"),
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
    p.add_argument("--predictive", action="store_true", help="also the predictive mode (after the law alone)")
    p.add_argument("--paced", action="store_true", help="the stream at its real time (200 Hz), not flat out")
    args = p.parse_args(argv)
    stream = measurement_stream(args.duration)
    runs = [bench(args.duration, stream=stream, paced=args.paced)]
    if args.predictive:
        runs.append(bench(args.duration, predictive=True, stream=stream, paced=args.paced))
        runs[1]["p99_ratio_to_law"] = runs[1]["p99_us"] / runs[0]["p99_us"]
    print(json.dumps(runs[0] if len(runs) == 1 else runs))
    print("| what | paced | p50 µs | p99 µs | max µs | p99 µs (c_c changed) | p99 µs during a choice (share) | "
          "choices: p50 / max ms (late) | goal |")
    print("|---|---|---|---|---|---|---|---|---|")
    for res in runs:
        choices = (f"{res['choice_p50_ms']:.0f} / {res['choice_max_ms']:.0f} ({res['choices']} done, "
                   f"{res['choices_late']} late)" if res["choices"] else "—")
        during = (f"{res['p99_us_during_choice']:.0f} ({100 * res['fraction_during_choice']:.1f} %)"
                  if res["choices"] else "—")
        print(f"| {res['what']} | {'yes' if res['paced'] else 'no'} | {res['p50_us']:.0f} | {res['p99_us']:.0f} | "
              f"{res['max_us']:.0f} | {res['p99_us_cc_changed']:.0f} | {during} | {choices} | "
              f"p99 ≤ {GOAL_P99_US:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
