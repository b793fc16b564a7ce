"""The lock's phase as a margin signal: fixed-c_c runs of the batch twin on the tuning seas, and per run the
share of the ring's drive capacity in use (``metrics.lock_utilisation``: from the float's pitch and yaw and
the ring angle, what a rig's encoders measure), beside the protocol's retention and net power.

    python scripts/lock_phase_scan.py [--seeds 1] [--duration 120] [--values 0.005 0.0075 0.01 0.015 0.02 0.03]

Tuning seas only (``jobs.evaluate.tuning_seas``): what is learnt here may shape a law, so it must not see
the held-out seas. Prints one JSON line, then a table: per sea and c_c, retention, net power, and the
utilisation's median and 90th percentile over t ≥ 10 s. docs/control.md §2 reads the result.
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
from gyropto_ros.metrics import lock_utilisation  # noqa: E402

DEFAULT_VALUES = (0.005, 0.0075, 0.01, 0.015, 0.02, 0.03)


def fixed_run(sea, coupling_cc: float, duration: float):
    """(the run's protocol metrics, its utilisation per sample, t) at a fixed c_c, nominal plant."""
    result, spectrum, omega0 = evaluate.simulate_run(evaluate.Run(sea, evaluate.CASES[0], "fixed", coupling_cc,
                                                                  duration=duration))
    pos, vel = result.positions, result.model.joint_velocities(result.states)
    u = lock_utilisation(result.t, pos[:, 0], pos[:, 1], pos[:, 2], vel[:, 2])
    return evaluate.metrics(result, spectrum, omega0), u, result.t


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[1], help="tuning seeds to use (of 1, 2)")
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--values", type=float, nargs="+", default=list(DEFAULT_VALUES))
    args = p.parse_args(argv)
    seas = [s for s in evaluate.tuning_seas() if s.seed in args.seeds]
    rows, t0 = [], time.monotonic()
    for k, sea in enumerate(seas):
        for cc in args.values:
            m, u, t = fixed_run(sea, cc, args.duration)
            late = u[t >= evaluate.SKIP]
            late = late[np.isfinite(late)]
            rows.append({"sea": sea.label, "coupling_cc": cc, "retention": m["retention"], "net_power": m["net_power"],
                         "utilisation_p50": float(np.median(late)), "utilisation_p90": float(np.percentile(late, 90))})
        print(f"[lock_phase_scan] {k + 1}/{len(seas)} seas, {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
    print(json.dumps({"script": "lock_phase_scan", "duration": args.duration, "rows": rows}))
    print("\n| sea | c_c | retention | net W | U p50 | U p90 |\n|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['sea']} | {r['coupling_cc']:g} | {r['retention']:.2f} | {r['net_power']:.2f} | "
              f"{r['utilisation_p50']:.2f} | {r['utilisation_p90']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
