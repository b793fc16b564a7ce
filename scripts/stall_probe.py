"""Where the ring stalls: the law and soft fixed c_c values on chosen seas, with the ring's mean speed over the
metrics' window beside ω0, so that a sea where no policy holds the band shows as one.

    python scripts/stall_probe.py [--seas held-out|tuning] [--hs 0.3 0.4] [--tp 2.275 2.5] [--seeds 1 2] \
        [--cases nominal "driver +20 %"] [--fixed 0.005 0.006 0.0075] [--duration 600] [--after 300] \
        [--workers 2] [--out log/stall_probe.json]

``--seas held-out`` takes the held-out seas whose Hs is in ``--hs`` and Tp in ``--tp`` (a diagnosis: nothing is
chosen from it); ``--seas tuning`` the tuning grid's seas of ``--seeds`` at those Hs and Tp. Each run's retention
and net power are the protocol's (``gyropto evaluate``'s), over t ≥ ``--after``; ``ring`` is the mean |ψ̇| over
that window [rad/s] and ``c_c`` the mean applied coupling [N m s]. Prints one JSON line, then a table.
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
from tune_law import known_cases, run_jobs  # noqa: E402


def chosen_seas(which: str, hs, tp, seeds) -> list[evaluate.Sea]:
    """The seas of ``which`` ("held-out" or "tuning", the latter with ``seeds``) whose Hs is in ``hs`` and Tp in
    ``tp``."""
    pool = evaluate.held_out_seas() if which == "held-out" else evaluate.tuning_seas(tuple(seeds))
    return [s for s in pool if any(abs(s.hs - h) < 1e-9 for h in hs) and any(abs(s.tp - p) < 1e-9 for p in tp)]


def one(run: evaluate.Run) -> dict:
    r = evaluate.run_policy(run)
    t, ring, cc = (np.array(r[k]) for k in ("trace_t", "trace_ring", "trace_cc"))
    keep = t >= run.after
    return {"sea": r["sea"], "case": r["case"], "policy": r["policy"], "retention": r["retention"],
            "net_power": r["net_power"], "omega0": r["omega0"], "ring": float(np.abs(ring[keep]).mean()),
            "applied_cc": float(cc[keep].mean())}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seas", choices=("held-out", "tuning"), default="held-out")
    p.add_argument("--hs", type=float, nargs="+", default=[0.3, 0.4])
    p.add_argument("--tp", type=float, nargs="+", default=[2.275, 2.5])
    p.add_argument("--seeds", type=int, nargs="+", default=list(evaluate.TUNING_SEEDS))
    p.add_argument("--cases", nargs="+", default=["nominal", "driver +20 %"])
    p.add_argument("--fixed", type=float, nargs="+", default=[0.005, 0.006, 0.0075])
    p.add_argument("--duration", type=float, default=600.0)
    p.add_argument("--after", type=float, default=300.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("log/stall_probe.json"))
    args = p.parse_args(argv)
    if not 0.0 <= args.after < args.duration:
        p.error(f"--after {args.after:g} must be in [0, --duration {args.duration:g})")
    cases = known_cases(p, args.cases)
    seas = chosen_seas(args.seas, args.hs, args.tp, args.seeds)
    if not seas:
        p.error(f"no {args.seas} sea at Hs {args.hs} and Tp {args.tp}")
    runs = [evaluate.Run(sea, cases[c], "law", duration=args.duration, after=args.after) for sea in seas
            for c in args.cases]
    runs += [evaluate.Run(sea, cases[c], "fixed", coupling_cc=cc, duration=args.duration, after=args.after)
             for sea in seas for c in args.cases for cc in args.fixed]
    t0 = time.monotonic()
    rows = run_jobs(one, runs, args.workers, "stall_probe")
    result = {"script": "stall_probe", "seas": args.seas, "duration": args.duration, "after": args.after,
              "seconds": time.monotonic() - t0, "runs": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result))
    print(json.dumps({k: v for k, v in result.items() if k != "runs"} | {"n_runs": len(rows)}))
    print("\n| sea | case | policy | retention | net W | ring [rad/s] | ω0 [rad/s] | applied c_c [N m s] |")
    print("|---|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["sea"], r["case"], r["policy"] != "law", r["policy"])):
        print(f"| {r['sea']} | {r['case']} | {r['policy']} | {r['retention']:.3f} | {r['net_power']:.3f} | "
              f"{r['ring']:.2f} | {r['omega0']:.2f} | {r['applied_cc']:.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
