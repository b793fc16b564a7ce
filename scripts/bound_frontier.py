"""What hindsight can do between the two bounds: the sync-first search of ``gyropto evaluate`` with a wider and
wider slack, from holding the band first (slack 0.05, the sync-first bound) to energy alone (slack 1, the
piecewise bound), on the held-out seas of a case; each point judged by the protocol's targets 2 and 4.

    python scripts/bound_frontier.py [--slack 0.05 0.1 0.2 0.3 0.5 1] [--evaluation log/evaluate/evaluation.json]
    python scripts/bound_frontier.py --segment 4 --lookahead 4     # a short foresight: 8 s of the sea ahead
    python scripts/bound_frontier.py --case "Jp -20 %" --predict nominal --segment 4 --lookahead 4

``--evaluation`` is the JSON of a ``gyropto evaluate`` run (held-out seas): the case's seas there are the seas
searched, and its fixed-c_c runs give target 2's reference (the best fixed c_c by mean retention, + 0.05, at no
less mean net power) and its piecewise bound target 4's (90 % of its mean net power, at no less retention). A
schedule is hindsight (the sea known), so a point that meets both says the targets do not exclude each other; a
causal law has less to go on.

With ``--segment`` and ``--lookahead`` (default the protocol's 20 s and 20 s) the search sees only that much of
the sea ahead and chooses a value that often: with the device's true state, about what a law could make of a
wave preview of ``segment + lookahead`` s by choosing among the same couplings. ``--predict nominal`` makes the
search predict with the configured device while the case's plant differs (a controller's model that is wrong
by the case's mismatch); the default predicts with the case's own plant.
Prints one JSON line and a table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gyropto_ros.jobs import evaluate  # noqa: E402


def _job(item):
    slack, sea, case, predict, duration, segment, lookahead = item
    evaluate.SYNC_FIRST_SLACK = slack  # read by evaluate.pick at each segment
    evaluate.SEGMENT, evaluate.LOOKAHEAD = segment, lookahead  # read by the search and the schedule's run
    r = evaluate.piecewise_bound(sea, case, duration, sync_first=True, predict_plant=predict)
    return {"slack": slack, **{k: r[k] for k in ("sea", "retention", "locked", "net_power", "schedule")}}


def references(path: Path, case: str) -> dict:
    """The case's seas (labels) and target 2's and 4's references from its runs in an evaluation's JSON."""
    runs = [r for r in json.loads(path.read_text())["runs"] if r["case"] == case]
    seas = sorted({r["sea"] for r in runs})
    policies = sorted({r["policy"] for r in runs})

    def mean(policy, key):
        return float(np.mean([r[key] for r in runs if r["policy"] == policy]))

    fixed = [p for p in policies if p.startswith("fixed ")]
    best = max(fixed, key=lambda p: mean(p, "retention"))
    return {"seas": seas, "best_fixed": best, "best_fixed_retention": mean(best, "retention"),
            "best_fixed_power": mean(best, "net_power"), "bound_retention": mean("piecewise bound", "retention"),
            "bound_power": mean("piecewise bound", "net_power"),
            "law": (mean("law", "retention"), mean("law", "net_power"))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--slack", nargs="+", type=float, default=[0.05, 0.1, 0.2, 0.3, 0.5, 1.0])
    p.add_argument("--evaluation", type=Path, default=Path("log/evaluate/evaluation.json"))
    p.add_argument("--case", default="nominal", help="the plant (a case of gyropto evaluate)")
    p.add_argument("--predict", choices=("case", "nominal"), default="case",
                   help="the model the search predicts with: the case's plant (hindsight) or the configured device")
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--segment", type=float, default=evaluate.SEGMENT, help="[s] how often a value is chosen")
    p.add_argument("--lookahead", type=float, default=evaluate.LOOKAHEAD,
                   help="[s] how far past its segment each value is scored")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("log/bound_frontier.json"))
    args = p.parse_args(argv)
    if not args.evaluation.is_file():
        p.error(f"{args.evaluation}: no such file (run ./run.sh gyropto evaluate first, or name its JSON)")
    if not (0.0 < args.segment <= args.duration and 0.0 <= args.lookahead):
        p.error("--segment must be in (0, duration] and --lookahead >= 0")
    if not all(0.0 <= s <= 1.0 for s in args.slack):
        p.error("--slack values are shares of the time in the band, in [0, 1]")
    cases = {c.name: c for c in evaluate.CASES}
    if args.case not in cases:
        p.error(f"unknown case {args.case!r}; known: {', '.join(cases)}")
    case = cases[args.case]
    ref = references(args.evaluation, case.name)
    seas = [s for s in evaluate.held_out_seas() if s.label in ref["seas"]]
    if not seas or len(seas) != len(ref["seas"]):
        p.error(f"{args.evaluation}: the case's seas {ref['seas']} are not held-out seas")
    predict = () if args.predict == "nominal" else case.plant
    items = [(s, sea, case, predict, args.duration, args.segment, args.lookahead) for s in args.slack for sea in seas]
    rows, t0 = [], time.monotonic()
    with ProcessPoolExecutor(args.workers) as pool:
        for i, r in enumerate(pool.map(_job, items, chunksize=1)):
            rows.append(r)
            if (i + 1) % len(seas) == 0:
                print(f"[bound_frontier] {i + 1}/{len(items)} schedules, {time.monotonic() - t0:.0f} s",
                      file=sys.stderr, flush=True)
    points = []
    for s in args.slack:
        mine = [r for r in rows if r["slack"] == s]
        retention = float(np.mean([r["retention"] for r in mine]))
        power = float(np.mean([r["net_power"] for r in mine]))
        points.append({"slack": s, "retention": retention, "net_power": power,
                       "locked": float(np.mean([r["locked"] for r in mine])),
                       "target2": bool(retention >= ref["best_fixed_retention"] + 0.05
                                       and power >= ref["best_fixed_power"]),
                       "target4": bool(power >= 0.9 * ref["bound_power"] and retention >= ref["bound_retention"])})
    result = {"script": "bound_frontier", "case": case.name, "predict": args.predict, "duration": args.duration,
              "segment": args.segment,
              "lookahead": args.lookahead, "references": ref,
              "seconds": time.monotonic() - t0, "points": points, "runs": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}))
    print(f"\ntarget 2: retention ≥ {ref['best_fixed_retention'] + 0.05:.3f} at ≥ {ref['best_fixed_power']:.2f} W "
          f"({ref['best_fixed']} + 0.05); target 4: ≥ {0.9 * ref['bound_power']:.2f} W at retention ≥ "
          f"{ref['bound_retention']:.3f}; the law: {ref['law'][0]:.3f} / {ref['law'][1]:.2f} W\n")
    print("| slack | retention | locked | net W | % of the piecewise bound | target 2 | target 4 |")
    print("|---|---|---|---|---|---|---|")
    for q in points:
        print(f"| {q['slack']:g} | {q['retention']:.3f} | {q['locked']:.3f} | {q['net_power']:.2f} | "
              f"{100 * q['net_power'] / ref['bound_power']:.0f} % | {'yes' if q['target2'] else 'no'} | "
              f"{'yes' if q['target4'] else 'no'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
