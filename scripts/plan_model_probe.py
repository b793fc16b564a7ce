"""How much of the predictive mode's loss in a float-inertia mismatch is its model's float: the law's batch runs
of a float-inertia case on the held-out seas twice, once as the protocol runs them (the mode's model is the
configured device) and once with the mode's model given the simulated device's float (an oracle: nothing on a
rig would know it), beside the case's fixed c_c runs.

    python scripts/plan_model_probe.py [--case "float inertia -20 %"] [--duration 120] [--workers 2]

Prints a table (law's retention / net power, seas dominated by a fixed c_c) and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gyropto_ros.jobs import evaluate  # noqa: E402

_configured_plant = evaluate.assemble


def _job(item):
    run, oracle = item
    asked = []

    def simulated_plant(plant=()):
        asked.append(not plant)
        return _configured_plant(plant or run.case.plant)

    if oracle:  # the mode's model (``_law`` builds it from ``assemble(())``) becomes the simulated device
        evaluate.assemble = simulated_plant
    try:
        result = evaluate.run_policy(run)
    finally:
        evaluate.assemble = _configured_plant
    if oracle and not any(asked):
        raise RuntimeError("the law's run did not ask for the configured plant: the oracle replaced nothing")
    return oracle, result


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--case", default="float inertia -20 %")
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    case = {c.name: c for c in evaluate.CASES}[args.case]
    seas = evaluate.held_out_seas()
    items = [(evaluate.Run(s, case, "law", duration=args.duration), oracle) for oracle in (False, True) for s in seas]
    items += [(evaluate.Run(s, case, "fixed", cc, duration=args.duration), False)
              for s in seas for cc in evaluate.FIXED_SWEEP]
    with multiprocessing.get_context("fork").Pool(args.workers) as pool:
        done = []
        for k, r in enumerate(pool.imap(_job, items)):
            done.append(r)
            if (k + 1) % 25 == 0:
                print(f"[plan_model_probe] {k + 1}/{len(items)} runs", file=sys.stderr)
    fixed = [r for _, r in done if r["policy"].startswith("fixed")]
    rows = []
    for oracle in (False, True):
        law = {r["sea"]: r for o, r in done if o == oracle and r["policy"] == "law"}
        dominated = [s for s, r in law.items()
                     if any(evaluate.dominates(f, r) for f in fixed if f["sea"] == s)]
        rows.append({"model": "the simulated float (oracle)" if oracle else "the configured float (as run)",
                     "retention": float(np.mean([r["retention"] for r in law.values()])),
                     "net_power": float(np.mean([r["net_power"] for r in law.values()])),
                     "mean_cc": float(np.mean([r["mean_cc"] for r in law.values()])),
                     "dominated": len(dominated), "dominated_in": dominated, "seas": len(law)})
    print(f"| {args.case}: the mode's model | retention | net W | mean c_c | dominated in |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['model']} | {r['retention']:.3f} | {r['net_power']:.2f} | {r['mean_cc']:.4f} | "
              f"{r['dominated']} of {r['seas']} |")
    print(json.dumps({"script": "plan_model_probe", "case": args.case, "duration": args.duration, "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
