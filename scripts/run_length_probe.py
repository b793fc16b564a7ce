"""How the protocol's verdict depends on the run length: long runs cut at several lengths, on the tuning seas.

    python scripts/run_length_probe.py [--cases nominal "driver +20 %"] [--duration 900] \
        [--cuts 120 240 480 900] [--window 60] [--workers 2] [--out log/run_length_probe.json]

Every run starts from the calibrated seed state (the ring at its start speed, in the band) and the metrics are
taken over t ≥ ``evaluate.SKIP``, so a run's retention mixes how long the seeded lock lasts with how well the ring
keeps or regains the band later. A causal run cut at T is the run of length T (the check below compares one cut
with a run of that length), so one long run per sea, case and policy gives every shorter length's metrics.

For each case (the law and every fixed c_c of ``evaluate.FIXED_SWEEP``, on the 24 tuning seas) and each cut it
reports the protocol's quantities: the law's and the best fixed c_c's (by mean retention) mean retention and net
power, the law's retention lead, and the seas in which some fixed c_c dominates the law. Per ``--window`` s window
it reports each policy's mean in-band share: where it levels off is the long-run share. Prints one JSON line, then
the tables.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gyropto_ros.jobs import evaluate  # noqa: E402
from gyropto_ros.metrics import sync_mask  # noqa: E402
from tune_law import known_cases, run_jobs  # noqa: E402


def _job(item):
    case, sea, policy, cc, duration, cuts, window = item
    run = evaluate.Run(sea, case, policy, cc, duration=duration)
    result, _, omega0 = evaluate.simulate_run(run)
    t, ring = result.t, result.ring_speed
    power, stored, ccs = result.generator_power, result.model.spin_energy(result.states), result.coupling_cc
    at = {}
    for cut in cuts:
        n = int(np.searchsorted(t, cut + 1e-9))
        m = evaluate.spin_metrics(t[:n], ring[:n], power[:n], stored[:n], ccs[:n], omega0)
        at[f"{cut:g}"] = {"retention": m["retention"], "net_power": m["net_power"]}
    mask = sync_mask(t, ring, omega0)
    edges = np.arange(evaluate.SKIP, duration + 1e-9, window)
    share = [float(np.mean(mask[(t >= a) & (t < b)])) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    return {"case": case.name, "sea": sea.label, "policy": run.label, "at": at, "windows": share}


def verdicts(rows: list[dict], case: str, cut: str) -> dict:
    """The protocol's quantities of ``case`` at ``cut`` (``evaluate.targets`` on the cut's aggregates): the law's
    and the best fixed c_c's (by mean retention) aggregates, the law's lead and the seas in which a fixed c_c
    dominates the law."""
    rs = [r for r in rows if r["case"] == case]
    seas = list(dict.fromkeys(r["sea"] for r in rs))
    by = {(r["sea"], r["policy"]): r["at"][cut] for r in rs}
    policies = list(dict.fromkeys(r["policy"] for r in rs))
    fixed = [p for p in policies if p != "law"]
    agg = {p: {k: float(np.mean([by[s, p][k] for s in seas])) for k in ("retention", "net_power")} for p in policies}
    dominated = sum(any(evaluate.dominates(by[s, p], by[s, "law"]) for p in fixed) for s in seas)
    t = evaluate.targets(agg, fixed, dominated, len(seas))  # the protocol's best fixed c_c and margins
    return {"law": agg["law"], "best_fixed": t["best_fixed"], "best": agg[t["best_fixed"]],
            "retention_lead": t["retention_margin"], "power_lead": t["power_margin"],
            "dominated": dominated, "seas": len(seas)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", nargs="+", default=["nominal", "driver +20 %"])
    p.add_argument("--duration", type=float, default=900.0)
    p.add_argument("--cuts", type=float, nargs="+", default=[120.0, 240.0, 480.0, 900.0])
    p.add_argument("--window", type=float, default=60.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("log/run_length_probe.json"))
    args = p.parse_args(argv)
    names = known_cases(p, args.cases)
    if not all(2 * evaluate.SKIP < c <= args.duration for c in args.cuts):
        p.error(f"every cut must be in ({2 * evaluate.SKIP:g}, --duration]")
    policies = [("law", 0.0)] + [("fixed", cc) for cc in evaluate.FIXED_SWEEP]
    items = [(names[c], s, pol, cc, args.duration, tuple(args.cuts), args.window)
             for c in args.cases for s in evaluate.tuning_seas() for pol, cc in policies]
    items.sort(key=lambda it: it[2] != "law")  # the slow law runs first, so the pool ends on short runs
    t0 = time.monotonic()
    rows = run_jobs(_job, items, args.workers, "run_length_probe")
    cuts = [f"{c:g}" for c in args.cuts]
    out = {"command": "python scripts/run_length_probe.py " + " ".join(sys.argv[1:] if argv is None else argv),
           "duration": args.duration, "window": args.window, "seconds": time.monotonic() - t0,
           "verdicts": {c: {cut: verdicts(rows, c, cut) for cut in cuts} for c in args.cases},
           "windows": {c: {pol: np.mean([r["windows"] for r in rows if r["case"] == c and r["policy"] == pol],
                                        axis=0).round(4).tolist()
                           for pol in dict.fromkeys(r["policy"] for r in rows)} for c in args.cases},
           "runs": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out))
    print(json.dumps({k: out[k] for k in ("command", "seconds", "verdicts")}))
    for c in args.cases:
        print(f"\n{c}: cut [s] | law retention / net W | best fixed (by retention) | retention lead | "
              "power lead [W] | dominated in")
        for cut in cuts:
            v = out["verdicts"][c][cut]
            print(f"  {cut:>5} | {v['law']['retention']:.3f} / {v['law']['net_power']:.2f} | {v['best_fixed']}: "
                  f"{v['best']['retention']:.3f} / {v['best']['net_power']:.2f} | {v['retention_lead']:+.3f} | "
                  f"{v['power_lead']:+.2f} | {v['dominated']} of {v['seas']}")
        print(f"  in-band share per {args.window:g} s window from {evaluate.SKIP:g} s:")
        for pol, w in out["windows"][c].items():
            print(f"    {pol:>12}: " + " ".join(f"{x:.2f}" for x in w))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
