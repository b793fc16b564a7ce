#!/usr/bin/env python3
"""Throughput of ``gyropto sweep``: cells per second on 1 and 2 Dask workers, Dask's overhead against a plain
loop over the same cells, and the time of a full 10 × 10 × 3 seeds × 8 strategies × 600 s sweep.

The cells: ``--seas`` seas of the full preset's grid (spread over it), one seed, every strategy (the law, the
six fixed c_c, the hindsight best constant with its refinement runs), ``--duration`` s each, exactly as the
sweep runs them (``jobs.sweep.plan`` and ``execute`` with an empty cache in a temporary folder). Measured in
one run, ``--repeat`` rounds interleaved (loop, 1 worker, 2 workers, loop, ...): a plain loop in this process
(``run_cell``/``hindsight_best_constant``, no Dask), a LocalCluster of 1 worker, one of 2 workers. Each
worker (and the loop) first runs one short cell so that imports, the model build and the compiled kernel are
not timed; the cluster's start-up is reported apart. Each round also times one law cell alone and two copies of
it at once in plain processes: the machine's own ceiling for the speed-up, whatever Dask does. Ratios use the
best round of each (a shared machine's load only ever slows a round down); the medians are reported too. The
full sweep's time is extrapolated from the best 2-worker round by the number of seas (every sea has the same
mix of strategies).
Prints one JSON line, then a table. Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _procs  # noqa: E402

if __name__ == "__main__":  # run as a script: one thread each for numpy's BLAS and numba, before they load
    _procs.one_core()

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's gyropto_ros first

from gyropto_ros.jobs.sweep import CellCache, execute, make_grid, plan, start_client  # noqa: E402
from gyropto_ros.jobs.sweep_cell import (  # noqa: E402
    hindsight_best_constant,
    load_sweep_config,
    run_cell,
)

FULL = {"seas": 100, "seeds": 3, "strategies": 8, "duration": 600.0}


def bench_cells(n_seas: int, duration: float):
    config = load_sweep_config()
    grid = make_grid(config, config.presets["full"])
    cells = plan(grid, config, [31], duration)
    seas = sorted({(c.hs, c.tp) for c in cells})
    pick = {seas[round(k * (len(seas) - 1) / max(1, n_seas - 1))] for k in range(n_seas)}
    return [c for c in cells if (c.hs, c.tp) in pick], config


def warm_cell(cells):
    return dataclasses.replace(cells[0], duration=25.0, strategy="law")


def plain_loop(cells) -> float:
    run_cell(warm_cell(cells))
    t0 = time.perf_counter()
    done = {}
    for c in cells:
        if c.strategy != "hindsight":
            done[c] = run_cell(c)
    for c in cells:
        if c.strategy == "hindsight":
            done[c] = hindsight_best_constant(c, {cc: done[c.fixed(cc)] for cc in c.search[0]})
    return time.perf_counter() - t0


def _warm(cell) -> None:
    run_cell(cell)


def _timed(cell) -> float:
    t0 = time.perf_counter()
    run_cell(cell)
    return time.perf_counter() - t0


def machine_run(cells, copies: int) -> float:
    """The wall time of ``copies`` copies of the set's first law cell, at once, in as many plain processes
    (no Dask; each process warmed first): one copy alone against two at once is the machine's own ceiling for
    the 1 → 2 worker speed-up (two busy cores share caches, memory bandwidth and the host's clock)."""
    import multiprocessing

    law = next(c for c in cells if c.strategy == "law")
    with multiprocessing.get_context("spawn").Pool(copies, initializer=_warm, initargs=(warm_cell(cells),)) as pool:
        pool.map(_warm, [warm_cell(cells)] * copies, chunksize=1)  # every process is warm before the clock starts
        t0 = time.perf_counter()
        pool.map(_timed, [law] * copies, chunksize=1)
        return time.perf_counter() - t0


def dask_run(cells, workers: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    client = start_client(None, workers)
    client.wait_for_workers(workers)
    warm = warm_cell(cells)
    client.run(lambda: bool(run_cell(warm)))  # on every worker
    startup = time.perf_counter() - t0
    try:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            results, failures = execute(cells, client, CellCache(Path(tmp), "bench"), progress=False,
                                        log=lambda s: None)
            seconds = time.perf_counter() - t0
        if failures or len(results) != len(cells):
            raise RuntimeError(f"{len(failures)} cells failed: {next(iter(failures.values()), '')}")
    finally:
        client.close()
        client.cluster.close()
    return seconds, startup


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seas", type=int, default=2, help="seas of the full grid (default 2)")
    p.add_argument("--repeat", type=int, default=3, help="rounds (default 3)")
    p.add_argument("--duration", type=float, default=600.0, help="seconds per run (default 600)")
    p.add_argument("--quick", action="store_true", help="smoke run: 1 sea, 25 s")
    args = p.parse_args(argv)
    if args.quick:
        args.seas, args.duration, args.repeat = 1, 25.0, 1
    cells, config = bench_cells(args.seas, args.duration)
    rounds = {"plain": [], "one": [], "two": [], "law_alone": [], "law_pair": []}
    startup1 = startup2 = 0.0
    for _ in range(args.repeat):
        rounds["plain"].append(plain_loop(cells))
        t, startup1 = dask_run(cells, 1)
        rounds["one"].append(t)
        t, startup2 = dask_run(cells, 2)
        rounds["two"].append(t)
        rounds["law_alone"].append(machine_run(cells, 1))
        rounds["law_pair"].append(machine_run(cells, 2))
    plain, one, two = (min(rounds[k]) for k in ("plain", "one", "two"))
    ceiling = 2.0 * min(rounds["law_alone"]) / min(rounds["law_pair"])
    n = len(cells)
    full_seas = FULL["seas"] * FULL["seeds"]
    report = {
        "seas": args.seas, "cells": n, "duration_s": args.duration, "strategies": len(config.fixed_cc) + 2,
        "plain_loop_s": plain, "dask_1_worker_s": one, "dask_2_workers_s": two,
        "cells_per_s_plain": n / plain, "cells_per_s_1_worker": n / one, "cells_per_s_2_workers": n / two,
        "speedup_1_to_2": one / two, "dask_overhead": one / plain - 1.0,
        "machine_ceiling_1_to_2": ceiling, "speedup_of_ceiling": one / two / ceiling,
        "rounds_s": rounds, "median_s": {k: float(np.median(v)) for k, v in rounds.items()},
        "cluster_startup_s": [startup1, startup2],
        "full_sweep": {**FULL, "cells": full_seas * FULL["strategies"],
                       "extrapolated_s": two * full_seas / args.seas * (FULL["duration"] / args.duration),
                       "from": f"the best 2-worker round of {args.seas} seas x 1 seed at {args.duration:g} s, "
                               "scaled by seas"
                               + (" and duration" if args.duration != FULL["duration"] else "")},
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
    }
    print(json.dumps(report))
    f = report["full_sweep"]
    print(f"{n} cells ({args.seas} seas x {report['strategies']} strategies, {args.duration:g} s runs)")
    print(f"{'':28s}{'best s':>10s}{'cells/s':>10s}{'median s':>10s}   (best of {args.repeat})")
    for label, key in (("plain loop (no Dask)", "plain"), ("Dask, 1 worker", "one"), ("Dask, 2 workers", "two")):
        best = min(rounds[key])
        print(f"{label:28s}{best:10.1f}{n / best:10.3f}{report['median_s'][key]:10.1f}")
    print(f"speed-up 1 -> 2 workers: {one / two:.2f}x; "
          f"Dask overhead over the loop: {100 * report['dask_overhead']:+.1f} %")
    print(f"the machine's ceiling (one law cell alone {min(rounds['law_alone']):.1f} s, two at once in plain "
          f"processes {min(rounds['law_pair']):.1f} s): {ceiling:.2f}x; Dask reaches "
          f"{100 * report['speedup_of_ceiling']:.0f} % of it")
    print(f"cluster start-up: {startup1:.1f} s (1 worker), {startup2:.1f} s (2 workers)")
    print(f"full sweep (10 x 10 x 3 seeds x 8 strategies x 600 s, {f['cells']} cells): "
          f"{f['extrapolated_s'] / 60:.0f} min on 2 workers (extrapolated from {f['from']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
