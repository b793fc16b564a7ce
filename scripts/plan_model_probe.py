"""How much of the predictive mode's loss in a float-inertia mismatch is its model's float: the law's batch runs
of a float-inertia case on the held-out seas three times, each judged by ``evaluate.summarize`` against the
case's fixed c_c runs:

- the mode's model has the configured device's float, not identified (``law_identify_float_window`` 0);
- as the protocol runs them: the configured float to start with, then the one identified online;
- the mode's model given the simulated device's float, not identified (an oracle: nothing on a rig would know
  it);
- with ``--perturb F [F ...]``, also the configured float × F each, not identified: how much the verdict moves
  with a small error of the model's float alone.

    python scripts/plan_model_probe.py [--case "float inertia -20 %"] [--perturb 0.99 1.01] [--duration 120] \
        [--workers 2]

Prints a table (law's retention / net power, seas dominated by a fixed c_c) and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gyropto_ros.jobs import evaluate  # noqa: E402

# the targets without a bound (the probe runs none: the case's bound is the protocol's, docs/control.md §5)
TARGETS = ("not_dominated_on_aggregate", "beats_best_fixed_by_0.05", "dominated_in_few_seas")
NOT_IDENTIFIED = (("law_identify_float_window", 0.0),)
MODELS = {  # the law's runs: (the mode's model given the simulated float, controller overrides)
    "the configured float, not identified": (False, NOT_IDENTIFIED),
    "the configured float, identified online (as run)": (False, ()),
    "the simulated float, not identified (oracle)": (True, NOT_IDENTIFIED),
}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--case", default="float inertia -20 %")
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--perturb", type=float, nargs="*", default=[], metavar="F",
                   help="also the configured float's own inertia × F in the mode's model, not identified")
    args = p.parse_args(argv)
    case = {c.name: c for c in evaluate.CASES}[args.case]
    seas = evaluate.held_out_seas()
    models = {name: (case.plant if oracle else (), overrides) for name, (oracle, overrides) in MODELS.items()}
    for f in args.perturb:
        models[f"the configured float x {f:g}, not identified"] = ((("inertia_float_lever", f),), NOT_IDENTIFIED)
    laws = [evaluate.Run(s, case, "law", duration=args.duration, overrides=overrides, plan_plant=plan_plant)
            for plan_plant, overrides in models.values() for s in seas]
    fixed = [evaluate.Run(s, case, "fixed", cc, duration=args.duration) for s in seas for cc in evaluate.FIXED_SWEEP]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        done = []
        for k, r in enumerate(pool.map(evaluate.run_policy, laws + fixed, chunksize=1)):
            done.append(r)
            if (k + 1) % 25 == 0:
                print(f"[plan_model_probe] {k + 1}/{len(laws) + len(fixed)} runs", file=sys.stderr)
    law_results, fixed_results = done[:len(laws)], done[len(laws):]
    rows = []
    for i, model in enumerate(models):
        results = [{**r, "case": model} for r in law_results[i * len(seas):(i + 1) * len(seas)] + fixed_results]
        s = evaluate.summarize(results)[model]
        law = s["table"]["law"]
        rows.append({"model": model, "retention": law["retention"], "net_power": law["net_power"],
                     "mean_cc": law["mean_cc"], "dominated": len(s["dominated_in"]), "dominated_in": s["dominated_in"],
                     "seas": len(s["seas"]), "targets": {k: s["targets"][k] for k in TARGETS}})
    print(f"| {args.case}: the mode's model | retention | net W | mean c_c | dominated in |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['model']} | {r['retention']:.3f} | {r['net_power']:.2f} | {r['mean_cc']:.4f} | "
              f"{r['dominated']} of {r['seas']} |")
    print(json.dumps({"script": "plan_model_probe", "case": args.case, "duration": args.duration, "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
