"""How the coupling driver's gain estimate (the float's Jp against the flywheel's, ``law_plan_driver_gain_estimate``)
separates a miscalibrated driver from a sound one, in the batch twin's law runs: what ``law_driver_gain_tolerance``
warns of.

    python scripts/driver_gain_probe.py [--seas tuning|held-out] [--cases nominal "driver +20 %" ...] \
        [--duration 120] [--after 60] [--tolerances 0.05 0.1 0.15] [--set KEY=VALUE ...] [--workers 2] \
        [--out log/driver_gain_probe.json]

Each run samples the estimate once a second while the controller tracks. For each case and tolerance it reports
the share of the sampled time after ``--after`` s with the estimate off 1 by more than the tolerance (a warning:
wanted in the driver cases, a false alarm in the others), the runs warned at all, and the estimate's 5th, 50th
and 95th percentiles, and its root-mean-square error from the case's own driver gain. ``--seas held-out --cases`` of
the sub-grid's cases take the sub-grid's 9 seas (``--subgrid``). ``--set`` (repeatable) overrides controller
parameters, as ``gyropto evaluate --set``, on the tuning seas only. Prints one JSON line, then a table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gyropto_ros.control import controller as controller_module  # noqa: E402
from gyropto_ros.jobs import evaluate  # noqa: E402
from tune_law import checked_variant, known_cases, run_jobs  # noqa: E402

SAMPLE_EVERY = 1.0  # [s] of the run between samples of the estimate
_samples: list[tuple[float, float, str]] = []  # (t, estimate, mode) of the run under way in this process
_measure = controller_module.Controller.on_measurement


def _recording(self, stamp, *args, **kwargs):
    out = _measure(self, stamp, *args, **kwargs)
    if not _samples or stamp >= _samples[-1][0] + SAMPLE_EVERY:
        d = out.diagnostics
        _samples.append((float(stamp), float(d.get("law_plan_driver_gain_estimate", math.nan)), d["mode"]))
    return out


controller_module.Controller.on_measurement = _recording


def _job(item):
    case, sea, duration, overrides = item
    _samples.clear()
    r = evaluate.run_policy(evaluate.Run(sea, case, "law", duration=duration, overrides=overrides))
    return {"case": case.name, "sea": r["sea"], "retention": r["retention"], "net_power": r["net_power"],
            "samples": list(_samples)}


def summarise(rows: list[dict], cases, tolerances, after: float) -> dict:
    """Per case: the estimates sampled after ``after`` s while tracking, their RMS error from the case's driver
    gain, and per tolerance the share of them off 1 by more than it and the runs with any."""
    gains = {c.name: c.driver_gain for c in evaluate.CASES}
    out = {}
    for c in cases:
        runs = [np.array([g for t, g, mode in r["samples"] if t >= after and mode == "tracking" and math.isfinite(g)])
                for r in rows if r["case"] == c]
        offs = [np.abs(run - 1.0) for run in runs]  # each run's judged samples' distance from 1
        judged = np.concatenate(runs) if runs else np.empty(0)
        every = np.abs(judged - 1.0)
        entry = {"runs": len(runs), "samples": int(judged.size),
                 "percentiles": [float(x) for x in np.percentile(judged, (5, 50, 95))] if judged.size else None,
                 "rms_error": float(np.sqrt(np.mean((judged - gains[c]) ** 2))) if judged.size else math.nan}
        for tol in tolerances:
            entry[f"{tol:g}"] = {"share": float(np.mean(every > tol)) if every.size else math.nan,
                                 "runs_warned": sum(bool(np.any(o > tol)) for o in offs)}
        out[c] = entry
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seas", choices=("tuning", "held-out"), default="tuning")
    p.add_argument("--subgrid", action="store_true", help="held-out: the 9-sea sub-grid, not all 25")
    p.add_argument("--cases", nargs="+", default=[c.name for c in evaluate.CASES])
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--after", type=float, default=60.0, help="[s] samples from then on are judged")
    p.add_argument("--tolerances", type=float, nargs="+", default=[0.05, 0.075, 0.1, 0.15, 0.2])
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a controller parameter (tuning seas only)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("log/driver_gain_probe.json"))
    args = p.parse_args(argv)
    names = known_cases(p, args.cases)
    overrides = ()
    if args.set:
        if args.seas != "tuning":
            p.error("--set only on the tuning seas: never tune on held-out seas")
        overrides = checked_variant(p, "--set:" + ",".join(args.set))[1]
    if args.seas == "tuning":
        seas = evaluate.tuning_seas()
    else:
        seas = evaluate.mismatch_seas() if args.subgrid else evaluate.held_out_seas()
    items = [(names[c], s, args.duration, overrides) for c in args.cases for s in seas]
    t0 = time.monotonic()
    rows = run_jobs(_job, items, args.workers, "driver_gain_probe")
    summary = summarise(rows, args.cases, args.tolerances, args.after)
    result = {"script": "driver_gain_probe", "seas": args.seas, "subgrid": args.subgrid, "n_seas": len(seas),
              "overrides": [list(o) for o in overrides], "duration": args.duration, "after": args.after,
              "seconds": time.monotonic() - t0, "summary": summary, "runs": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}))
    print("\n| case | runs | estimate p5 / p50 / p95 | RMS error | " + " | ".join(
        f"off > {t:g}: share / runs" for t in args.tolerances) + " |")
    print("|---" * (len(args.tolerances) + 4) + "|")
    for c, e in summary.items():
        pct = " / ".join(f"{x:.3f}" for x in e["percentiles"]) if e["percentiles"] else "none"
        cells = [f"{e[f'{t:g}']['share']:.3f} / {e[f'{t:g}']['runs_warned']}" for t in args.tolerances]
        print(f"| {c} | {e['runs']} | {pct} | {e['rms_error']:.3f} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
