"""``gyropto sweep``: the operating envelope of the device over a site's sea-state scatter, on Dask.

The grid is the scatter's Hs × Tz bins (``config/sweep.yaml`` presets), Froude-scaled to the device; each sea
runs with several seeds and every strategy: the semi-active law, the fixed c_c set and the hindsight best
constant (``jobs/sweep_cell.py``). Cells are independent Dask tasks on an embedded ``LocalCluster`` (default)
or the cluster of ``--scheduler tcp://HOST:8786``. Each finished cell is stored at once in the cache under a
key of its inputs and the code version, so a rerun (after an interruption, a crash, a killed worker) computes
only what is missing. A cell whose task raises is retried ``--retries`` times; one whose worker dies (killed,
out of memory) is run again on another worker (up to Dask's allowed-failures, 3). Then it is reported with
its error, and the rest of the sweep goes on.

Outputs in ``--out`` (``jobs/envelope.py``): ``cells.parquet`` (tidy table, units in the schema),
``envelope.nc`` (xarray dataset), ``matrices.nc`` (MHKiT capture-width, energy-flux and power matrices),
``summary.json``/``summary.md`` (annual energy per strategy, validity), ``envelope*.png`` (heatmaps),
``failures.json``. The dependencies (``requirements-sweep.txt``) are installed by ``./run.sh gyropto sweep``
on first use.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import signal
import sys
import time
import traceback
import uuid
from pathlib import Path

from gyropto_ros.io.processes import take_signals  # rclpy-free: the same rule as io.stop's StopRequest
from gyropto_ros.jobs.sweep_cell import (
    Cell,
    SweepConfig,
    cell_key,
    code_version,
    hindsight_best_constant,
    load_sweep_config,
    run_cell,
)

SWEEP_MODULES = ("dask", "distributed", "pyarrow", "xarray", "netCDF4", "tqdm", "mhkit")
REQUIREMENTS = "requirements-sweep.txt"


def missing_modules(modules=SWEEP_MODULES) -> list[str]:
    import importlib.util

    return [m for m in modules if importlib.util.find_spec(m) is None]


# ---- the grid ---------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Grid:
    """The sweep's seas: the selected scatter (full scale), its Froude scaling and the model-scale axes."""

    scatter: object  # waves.scatter.Scatter (the selection)
    scale: object  # waves.scatter.FroudeScale
    gamma: float
    tp_over_tz: float
    te_over_tz: float

    @property
    def hs(self):
        """Model-scale significant heights [m] (rows)."""
        return self.scatter.hs * self.scale.length

    @property
    def tz(self):
        """Model-scale zero-crossing periods [s] (columns)."""
        return self.scatter.tz * self.scale.time

    @property
    def tp(self):
        return self.tz * self.tp_over_tz

    @property
    def te(self):
        return self.tz * self.te_over_tz


def make_grid(config: SweepConfig, preset: dict) -> Grid:
    from gyropto_ros.waves.scatter import FroudeScale, jonswap_period_ratios, load_scatter

    scatter = load_scatter(config.scatter).select(tuple(preset["hs_range"]), tuple(preset["tz_range"]),
                                                  int(preset["merge"]))
    ratios = jonswap_period_ratios(config.gamma)
    return Grid(scatter, FroudeScale(config.froude_scale, 1000.0, config.seawater_density), config.gamma,
                ratios["tp_over_tz"], ratios["te_over_tz"])


def plan(grid: Grid, config: SweepConfig, seeds, duration: float, plant: tuple = ()) -> list[Cell]:
    """Every cell of the sweep: per sea and seed the law (starting from the device's c_c, the seed's 0.052),
    each fixed c_c and the hindsight best constant."""
    from gyropto_ros.model import load_device

    start_cc = load_device().coupling_cc
    cells = []
    for hs in grid.hs:
        for tp in grid.tp:
            for seed in seeds:
                base = Cell(round(float(hs), 6), round(float(tp), 6), config.gamma, int(seed), "law", start_cc,
                            float(duration), config.skip, config.ramp, tuple(sorted(plant)))
                cells.append(base)
                cells += [base.fixed(cc) for cc in config.fixed_cc]
                cells.append(dataclasses.replace(base, strategy="hindsight", coupling_cc=0.0,
                                                 search=(config.fixed_cc, config.hindsight_evaluations)))
    return cells


# ---- the cache --------------------------------------------------------------------------------------------
class CellCache:
    """One JSON file per finished cell, ``<root>/<key[:2]>/<key>.json`` (written atomically)."""

    def __init__(self, root: Path, version: str):
        self.root = Path(root)
        self.version = version

    def path(self, cell: Cell) -> Path:
        key = cell_key(cell, self.version)
        return self.root / key[:2] / f"{key}.json"

    def get(self, cell: Cell) -> dict | None:
        p = self.path(cell)
        try:
            return json.loads(p.read_text())["result"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            return None

    def put(self, cell: Cell, result: dict) -> None:
        p = self.path(cell)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps({"cell": dataclasses.asdict(cell), "version": self.version, "result": result}))
        os.replace(tmp, p)


# ---- running it on Dask -----------------------------------------------------------------------------------
def start_client(scheduler: str | None, workers: int):
    """A Dask client: of the cluster at ``scheduler``, or of an embedded LocalCluster with ``workers`` one-thread
    worker processes. A task whose worker dies is run again on another one, up to Dask's
    ``distributed.scheduler.allowed-failures`` times (3), then it fails with ``KilledWorker``."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="30s")
    # A cell is seconds of pure Python holding the GIL. The worker's statistical profiler (100 Hz), its
    # event-loop tick (50 Hz) and memory monitor (10 Hz) each take the GIL from it. Two law cells on 1 worker
    # against a plain loop: +9 % and +17 % with Dask's defaults, −1 % to +10 % with these (docs/benchmarks.md).
    # The nanny also starts its workers with MALLOC_TRIM_THRESHOLD_=65536, so that glibc hands freed memory
    # back at once: a cell holds tens of MB, and the trimming cost a law cell 40–70 % more page faults and
    # 1–3 % of its time; it is left out.
    dask.config.set({"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "500ms",
                     "distributed.worker.memory.monitor-interval": "1s",
                     "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None})
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.WARNING)  # a dead worker is reported by its nanny
    return Client(cluster)


def _task_key(cell: Cell, version: str) -> str:
    """A Dask key naming the cell, unique per submission (the cache, not Dask, decides what is computed)."""
    return f"{cell.label.replace(' ', '-')}-{cell_key(cell, version)[:16]}-{uuid.uuid4().hex[:8]}"


def _error(future) -> str:
    exc = future.exception()
    tb = "".join(traceback.format_tb(future.traceback())) if future.traceback() else ""
    return f"{type(exc).__name__}: {exc}" + (f"\n{tb}" if tb else "")


EXIT_INTERRUPTED = 130  # as a shell reports a process ended by SIGINT


class _Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP, taken as Ctrl-C is: finished cells are in the cache, the cluster is closed."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _stop_on_signal(signum, frame):
    raise _Stopped(signum)


def _take_stop_signals() -> dict:
    """SIGTERM (systemd, kill, a batch scheduler) and SIGHUP (the terminal or ssh session going away) end the
    sweep as Ctrl-C does, instead of at once with the cluster's processes left to themselves. A SIGHUP that
    the process was started to ignore (``nohup``) stays ignored. Returns the previous handlers."""
    return take_signals((signal.SIGTERM, signal.SIGHUP), _stop_on_signal)


def close_client(client, own_cluster: bool, quiet: bool = False) -> None:
    """Close ``client`` (its futures are released with it) and the embedded cluster if it is ours. ``quiet``:
    Dask's own logs of tasks cancelled mid-flight are left out (they are expected after an interrupt)."""
    import logging

    if quiet:
        logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)
    try:
        client.close()
        if own_cluster and client.cluster is not None:
            client.cluster.close()
    except KeyboardInterrupt:  # a second Ctrl-C while closing: the processes go with ours
        pass


def execute(cells: list[Cell], client, cache: CellCache, runner=run_cell, hindsight=hindsight_best_constant,
            retries: int = 1, progress: bool = True, log=print) -> tuple[dict, dict]:
    """Run the cells not in ``cache`` on ``client``; store each result in the cache as it arrives.

    Returns ({cell: result}, {cell: error}) over all cells (cached ones included). A hindsight cell waits for
    the fixed cells of its sea (their futures, or their cached results)."""
    from distributed import as_completed
    from tqdm import tqdm

    results, failures = {}, {}
    for c in cells:
        r = cache.get(c)
        if r is not None:
            results[c] = r
    futures = {}
    pending = {}  # the fixed cells' future or result per (sea, c_c)
    for c in cells:
        if c.strategy == "hindsight" or c in results:
            continue
        f = client.submit(runner, c, key=_task_key(c, cache.version), pure=False,
                          retries=retries, priority=2 if c.strategy == "law" else 1)
        futures[f] = c
        pending[(c.sea, c.coupling_cc)] = f
    for c in cells:
        if c.strategy != "hindsight" or c in results:
            continue
        fixed = {}
        for cc in c.search[0]:
            fixed[cc] = pending.get((c.sea, cc), results.get(c.fixed(cc)))
        f = client.submit(hindsight, c, fixed, runner, key=_task_key(c, cache.version), pure=False,
                          retries=retries, priority=0)
        futures[f] = c
    cached = len(results)
    log(f"[sweep] {len(cells)} cells: {cached} from the cache, {len(futures)} to compute")
    bar = tqdm(total=len(cells), initial=cached, unit="cell", disable=not progress, file=sys.stderr,
               mininterval=1.0, smoothing=0.1)
    try:
        ready = as_completed(list(futures))
        for f in ready:
            c = futures[f]
            if f.status == "error":
                failures[c] = _error(f)
                log(f"[sweep] failed: {c.label}, Hs {c.hs:g} m Tp {c.tp:g} s seed {c.seed}: "
                    f"{failures[c].splitlines()[0]}")
            else:
                try:
                    r = f.result(timeout=60)
                except Exception:  # its result was held by a worker that died since: Dask recomputes it
                    ready.add(f)
                    continue
                cache.put(c, r)
                results[c] = r
            bar.update(1)
            f.release()
    except KeyboardInterrupt:  # the futures go with the client (``run`` closes it)
        log(f"[sweep] interrupted: {len(results) - cached} new cells are in the cache; run again to resume")
        raise
    finally:
        bar.close()
    return results, failures


# ---- the command ------------------------------------------------------------------------------------------
def _plant(values) -> tuple:
    out = []
    for v in values or ():
        key, _, factor = v.partition("=")
        try:
            out.append((key, float(factor)))
        except ValueError:
            raise SystemExit(f"gyropto sweep: --plant {v!r}: expected KEY=FACTOR, e.g. generator_cg=1.2") from None
    return tuple(out)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="small", help="grid of config/sweep.yaml (small: minutes; full: hours)")
    p.add_argument("--out", type=Path, help="output folder (default log/sweep/<preset>)")
    p.add_argument("--cache", type=Path, default=Path("log/sweep/cache"), help="cell cache (default log/sweep/cache)")
    p.add_argument("--scheduler", help="address of a Dask scheduler (tcp://HOST:8786); default: a LocalCluster")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                   help="LocalCluster worker processes (default 2)")
    p.add_argument("--seeds", type=int, help="seeds per sea (default: the preset's)")
    p.add_argument("--duration", type=float, help="seconds per run (default: the preset's)")
    p.add_argument("--plant", action="append", metavar="KEY=FACTOR",
                   help="simulate a plant variant, e.g. generator_cg=1.2 (the controller is not told)")
    p.add_argument("--retries", type=int, default=1, help="retries of a failed cell (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    missing = missing_modules()
    if missing:
        print(f"gyropto sweep: missing {', '.join(missing)}; install them with "
              f"`.venv/bin/pip install -r {REQUIREMENTS}` (./run.sh gyropto sweep does it on first use)")
        return 2
    config = load_sweep_config()
    if args.preset not in config.presets:
        print(f"gyropto sweep: --preset {args.preset!r}: one of {', '.join(config.presets)} (config/sweep.yaml)")
        return 2
    preset = dict(config.presets[args.preset])
    seeds = list(preset["seeds"])
    if args.seeds is not None:
        seeds = [seeds[0] + k for k in range(args.seeds)]
    duration = float(args.duration if args.duration is not None else preset["duration"])
    if not (duration > 2 * config.skip and seeds and args.workers >= 1 and args.retries >= 0):
        print(f"gyropto sweep: --duration must be > {2 * config.skip:g} s, --seeds and --workers >= 1, "
              "--retries >= 0")
        return 2
    out = args.out or Path("log/sweep") / args.preset
    grid = make_grid(config, preset)
    cells = plan(grid, config, seeds, duration, _plant(args.plant))
    cache = CellCache(args.cache, code_version())
    t0 = time.perf_counter()
    previous = _take_stop_signals()
    try:
        client = start_client(args.scheduler, args.workers)
        try:
            print(f"[sweep] {args.preset}: {len(grid.hs)} × {len(grid.tp)} seas × {len(seeds)} seeds × "
                  f"{len(config.fixed_cc) + 2} strategies, {duration:g} s each, on {client}")
            results, failures = execute(cells, client, cache, retries=args.retries,
                                        progress=not args.no_progress)
        except KeyboardInterrupt as stop:  # execute said what is kept; no traceback for a Ctrl-C
            close_client(client, own_cluster=not args.scheduler, quiet=True)
            return 128 + stop.signum if isinstance(stop, _Stopped) else EXIT_INTERRUPTED
        close_client(client, own_cluster=not args.scheduler)
    except _Stopped as stop:  # while the cluster started or closed
        return 128 + stop.signum
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    seconds = time.perf_counter() - t0
    from gyropto_ros.jobs.envelope import write_outputs

    write_outputs(out, grid, config, cells, results, failures,
                            {"preset": args.preset, "seeds": seeds, "duration": duration, "seconds": seconds,
                             "code_version": cache.version, "plant": dict(_plant(args.plant))})
    print((out / "summary.md").read_text())
    print(f"[sweep] {len(results)}/{len(cells)} cells, {len(failures)} failed, {seconds:.0f} s; outputs in {out}")
    return 1 if failures else 0
