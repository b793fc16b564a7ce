"""``gyropto evaluate``: the semi-active c_c law against fixed c_c over many seas (batch, no ROS).

Each case is one sea × one policy, run through the 4-DOF model (``model.simulate``) for ``--duration``
seconds from the seed start (ψ(0) = 3.5 rad, ψ̇(0) = −ω0, ϑ̇(0) = N ψ̇(0)). The law runs the pure
``control.Controller`` exactly as the node does, fed the encoder angles through the simulator's sensor
model (``model.sensors``: 4096 counts/rev + noise), once per control period (200 Hz). Fixed policies hold
one c_c for the whole run.

Metrics (``gyropto_ros.metrics``), over t ≥ ``SKIP`` (one sync window: the start is in sync by
construction and is not credited): sync retention (fraction of time in sync: the 10 s trailing mean of
|ψ̇| within ±25 % of the peak frequency ω0), mean generator power [W], and the power's coefficient of
variation (std/mean). Aggregates are means over all seas. Verdict: the law must beat fixed 0.052 on
retention at no less mean power, and no fixed c_c may beat it on both.

Outputs in ``--out``: ``evaluation.json`` (every case), ``evaluation.md`` (tables), ``evaluation.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SKIP = 10.0  # [s] metrics start after one sync window
FIXED_SWEEP = (0.005, 0.01, 0.015, 0.02, 0.03, 0.052, 0.1)  # [N m s]
SEED_CC = 0.052
# JONSWAP seas (Hs [m], Tp [s], γ): lab-scale, energetic enough to drive the lock, irregular enough to break it
JONSWAP_SEAS = ((0.4, 1.8, 3.3), (0.5, 1.8, 3.3), (0.6, 1.8, 3.3), (0.5, 2.0, 3.3), (0.5, 2.2, 3.3))
SEEDS = (11, 12, 13, 14)  # held out: the law was tuned on seeds 1–2 (docs/control.md)
RAMP = 10.0  # [s] cosine ramp of the JONSWAP seas
SENSOR_COUNTS = 4096
SENSOR_NOISE = 1.0e-4  # [rad]


@dataclass(frozen=True)
class Case:
    sea: str  # "jonswap" | "two_harmonic"
    hs: float
    tp: float
    gamma: float
    seed: int
    policy: str  # "law" | "fixed"
    coupling_cc: float  # fixed value, or the law's start value
    duration: float
    overrides: tuple = ()  # (key, value) pairs on the controller config (exploration)

    @property
    def sea_label(self) -> str:
        if self.sea == "two_harmonic":
            return "two-harmonic"
        return f"JONSWAP Hs {self.hs:g} m Tp {self.tp:g} s γ {self.gamma:g}"

    @property
    def policy_label(self) -> str:
        return "law" if self.policy == "law" else f"fixed {self.coupling_cc:g}"


def _sea(case: Case):
    from gyropto_ros.waves import jonswap, load_sea_state

    if case.sea == "two_harmonic":
        return load_sea_state("two_harmonic")
    return jonswap(case.hs, case.tp, case.gamma, case.seed, ramp_duration=RAMP)


_MODEL = None


def _model():
    global _MODEL
    if _MODEL is None:
        from gyropto_ros.model import GyroptoModel, load_device, load_hydrodynamics

        device = load_device()
        hydro = load_hydrodynamics(device)
        _MODEL = (GyroptoModel(device, hydro, dof=4), hydro)
    return _MODEL


def run_case(case: Case) -> dict:
    """One simulation; returns the case's metrics (and a thinned ring-speed trace for the plot)."""
    from gyropto_ros.control import Controller, load_controller_config
    from gyropto_ros.metrics import coefficient_of_variation, sync_retention
    from gyropto_ros.model import SpectralExcitation, simulate
    from gyropto_ros.model.sensors import SensorConfig, SensorModel

    t0 = time.perf_counter()
    model, hydro = _model()
    sea = _sea(case)
    omega0 = float(sea.peak_frequency)
    excitation = SpectralExcitation(hydro, sea).tabulate(0.0, case.duration + 1.0, 0.01)
    x0 = model.initial_state(ring=3.5, ring_speed=-omega0)
    controller = None
    if case.policy == "law":
        config = load_controller_config()
        if case.overrides:
            config = config.replace(**dict(case.overrides))
        core = Controller(config)
        sensors = SensorModel(SensorConfig((SENSOR_COUNTS,) * 5, (SENSOR_NOISE,) * 5, (0.0,) * 5, case.seed))

        def controller(t, positions, velocities, cc_applied):
            measured, _ = sensors.measure(positions, velocities)
            return core.on_measurement(t, measured, cc_applied).coupling_cc

    result = simulate(model, excitation, case.duration, 0.005, coupling_cc=case.coupling_cc, controller=controller,
                      x0=x0)
    t, ring, power = result.t, result.ring_speed, result.generator_power
    keep = t >= SKIP
    out = {
        "sea": case.sea_label, "seed": case.seed, "policy": case.policy_label, "omega0": omega0,
        "retention": sync_retention(t, ring, omega0, after=SKIP),
        "mean_power": float(np.mean(power[keep])),
        "power_cov": coefficient_of_variation(power[keep]),
        "mean_cc": float(np.mean(result.coupling_cc[keep])),
        "seconds": time.perf_counter() - t0,
    }
    every = max(1, int(round(0.5 / 0.005)))
    out["trace_t"] = t[::every].tolist()
    out["trace_ring"] = ring[::every].tolist()
    out["trace_cc"] = result.coupling_cc[::every].tolist()
    return out


def cases(duration: float, seeds=SEEDS, seas=JONSWAP_SEAS, sweep=FIXED_SWEEP, overrides=()) -> list[Case]:
    out = []
    sea_list = [("jonswap", hs, tp, g, s) for hs, tp, g in seas for s in seeds] + [("two_harmonic", 0, 0, 0, 0)]
    for sea, hs, tp, g, s in sea_list:
        out.append(Case(sea, hs, tp, g, s, "law", SEED_CC, duration, tuple(overrides)))
        for cc in sweep:
            out.append(Case(sea, hs, tp, g, s, "fixed", cc, duration))
    return out


def summarise(results: list[dict]) -> dict:
    policies = sorted({r["policy"] for r in results}, key=lambda p: (p != "law", float(p.split()[-1]) if p != "law"
                                                                     else 0.0))
    table = {}
    for p in policies:
        rs = [r for r in results if r["policy"] == p]
        table[p] = {
            "retention": float(np.mean([r["retention"] for r in rs])),
            "mean_power": float(np.mean([r["mean_power"] for r in rs])),
            "power_cov": float(np.nanmean([r["power_cov"] for r in rs])),
            "mean_cc": float(np.mean([r["mean_cc"] for r in rs])),
            "runs": len(rs),
            "runs_in_sync_90": int(sum(r["retention"] >= 0.9 for r in rs)),
        }
    law = table["law"]
    seed = table[f"fixed {SEED_CC:g}"]
    dominated_by = [p for p, v in table.items() if p != "law" and v["retention"] >= law["retention"]
                    and v["mean_power"] >= law["mean_power"]]
    lost_seed = sorted({r["sea"] + f" seed {r['seed']}" for r in results
                        if r["policy"] == f"fixed {SEED_CC:g}" and r["retention"] < 0.9})
    verdict = {
        "law_beats_fixed_0.052_on_retention": law["retention"] > seed["retention"],
        "law_power_not_below_fixed_0.052": law["mean_power"] >= seed["mean_power"],
        "no_fixed_cc_beats_law_on_both": not dominated_by,
        "dominated_by": dominated_by,
        "seas_where_fixed_0.052_loses_sync": lost_seed,
    }
    verdict["pass"] = (verdict["law_beats_fixed_0.052_on_retention"] and verdict["law_power_not_below_fixed_0.052"]
                       and verdict["no_fixed_cc_beats_law_on_both"] and bool(lost_seed))
    return {"table": table, "verdict": verdict}


def markdown(summary: dict, results: list[dict], duration: float, seconds: float) -> str:
    lines = [f"Seas: {len({(r['sea'], r['seed']) for r in results})} ({duration:g} s each); "
             f"wall time {seconds:.0f} s.", "",
             "| policy | sync retention | mean power [W] | power CoV | mean c_c [N m s] | runs ≥ 90 % in sync |",
             "|---|---|---|---|---|---|"]
    for p, v in summary["table"].items():
        lines.append(f"| {p} | {v['retention']:.3f} | {v['mean_power']:.3f} | {v['power_cov']:.3f} | "
                     f"{v['mean_cc']:.4f} | {v['runs_in_sync_90']}/{v['runs']} |")
    v = summary["verdict"]
    lines += ["", f"Verdict: {'PASS' if v['pass'] else 'FAIL'} — law beats fixed 0.052 on retention: "
              f"{v['law_beats_fixed_0.052_on_retention']}; power not below: {v['law_power_not_below_fixed_0.052']}; "
              f"no fixed c_c better on both: {v['no_fixed_cc_beats_law_on_both']}"
              + (f" (dominated by {', '.join(v['dominated_by'])})" if v["dominated_by"] else "") + ".",
              f"Fixed 0.052 keeps < 90 % sync in {len(v['seas_where_fixed_0.052_loses_sync'])} of the seas.", "",
              "Per sea (retention / mean power W):", "",
              "| sea | seed | law | fixed 0.052 | best fixed (retention) |", "|---|---|---|---|---|"]
    by_sea = {}
    for r in results:
        by_sea.setdefault((r["sea"], r["seed"]), {})[r["policy"]] = r
    for (sea, seed), rs in by_sea.items():
        fixed = {p: r for p, r in rs.items() if p != "law"}
        best = max(fixed.items(), key=lambda kv: (kv[1]["retention"], kv[1]["mean_power"]))
        lines.append(f"| {sea} | {seed} | {rs['law']['retention']:.2f} / {rs['law']['mean_power']:.2f} | "
                     f"{rs['fixed 0.052']['retention']:.2f} / {rs['fixed 0.052']['mean_power']:.2f} | "
                     f"{best[0]}: {best[1]['retention']:.2f} / {best[1]['mean_power']:.2f} |")
    return "\n".join(lines) + "\n"


def plot(summary: dict, results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for p, v in summary["table"].items():
        law = p == "law"
        ax1.plot(v["retention"], v["mean_power"], "*" if law else "o", ms=14 if law else 7,
                 color="C3" if law else "C0")
        ax1.annotate(p, (v["retention"], v["mean_power"]), textcoords="offset points", xytext=(5, 4), fontsize=8)
    ax1.set_xlabel("sync retention (mean over seas)")
    ax1.set_ylabel("mean generator power [W]")
    ax1.set_title("semi-active law vs fixed c_c")
    ax1.grid(alpha=0.3)
    # the sea where the law gains most over fixed 0.052: the sync signal (10 s trailing mean of |ψ̇|)
    from gyropto_ros.metrics import SYNC_TOLERANCE, SYNC_WINDOW, trailing_mean

    pairs = {}
    for r in results:
        pairs.setdefault((r["sea"], r["seed"]), {})[r["policy"]] = r
    key = max(pairs, key=lambda k: pairs[k]["law"]["retention"] - pairs[k]["fixed 0.052"]["retention"])
    fixed = {p: r for p, r in pairs[key].items() if p != "law"}
    best = max(fixed, key=lambda p: (fixed[p]["retention"], fixed[p]["mean_power"]))
    for p, color in (("law", "C3"), ("fixed 0.052", "C0"), (best, "C1")):
        r = pairs[key][p]
        t = np.asarray(r["trace_t"])
        ax2.plot(t, np.abs(trailing_mean(t, np.asarray(r["trace_ring"]), SYNC_WINDOW)), color=color,
                 label=f"{p}: retention {r['retention']:.2f}, {r['mean_power']:.2f} W")
    w0 = pairs[key]["law"]["omega0"]
    ax2.axhspan(w0 * (1 - SYNC_TOLERANCE), w0 * (1 + SYNC_TOLERANCE), color="0.85", zorder=0, label="in sync")
    ax3 = ax2.twinx()
    ax3.plot(pairs[key]["law"]["trace_t"], pairs[key]["law"]["trace_cc"], color="C2", lw=0.6, alpha=0.7)
    ax3.set_ylabel("law c_c [N m s] (green)")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel(f"{SYNC_WINDOW:g} s mean of |ψ̇| [rad/s]")
    ax2.set_title(f"{key[0]}, seed {key[1]}", fontsize=9)
    ax2.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def evaluate(duration: float, workers: int, out: Path, seeds=SEEDS, overrides=(), progress=print) -> dict:
    t0 = time.perf_counter()
    todo = cases(duration, seeds=seeds, overrides=overrides)
    # the law runs are the slow ones: start them first
    todo.sort(key=lambda c: c.policy != "law")
    results = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, r in enumerate(pool.map(run_case, todo, chunksize=1)):
            results.append(r)
            if progress and (i + 1) % 20 == 0:
                progress(f"[evaluate] {i + 1}/{len(todo)} cases, {time.perf_counter() - t0:.0f} s")
    summary = summarise(results)
    seconds = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    (out / "evaluation.json").write_text(json.dumps(
        {"summary": summary, "duration": duration, "seconds": seconds,
         "cases": [{k: v for k, v in r.items() if not k.startswith("trace")} for r in results]}, indent=1))
    (out / "evaluation.md").write_text(markdown(summary, results, duration, seconds))
    (out / "evaluation_traces.json").write_text(json.dumps(results))
    plot(summary, results, out / "evaluation.png")
    return {"summary": summary, "seconds": seconds, "results": results}


def replot(out: Path) -> None:
    """Redraw ``evaluation.png`` from a finished run's ``evaluation_traces.json``."""
    results = json.loads((out / "evaluation_traces.json").read_text())
    plot(summarise(results), results, out / "evaluation.png")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("log/evaluate"), help="output folder (default log/evaluate)")
    p.add_argument("--duration", type=float, default=240.0, help="seconds per run (default 240)")
    p.add_argument("--seeds", type=int, default=len(SEEDS), help=f"JONSWAP seeds per sea (default {len(SEEDS)}: "
                   f"{', '.join(map(str, SEEDS))})")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="processes (default 2)")


def run(args) -> int:
    if not (args.duration > 2 * SKIP and args.seeds >= 1 and args.workers >= 1):
        print(f"gyropto evaluate: --duration must be > {2 * SKIP:g} s, --seeds and --workers >= 1")
        return 2
    res = evaluate(args.duration, args.workers, args.out, seeds=tuple(SEEDS[0] + k for k in range(args.seeds)))
    print((args.out / "evaluation.md").read_text())
    v = res["summary"]["verdict"]
    print(f"[evaluate] {'PASS' if v['pass'] else 'FAIL'}; outputs in {args.out}")
    return 0 if v["pass"] else 1
