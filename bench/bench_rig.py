#!/usr/bin/env python3
"""controller_node against a rig double at 200, 500 and 1000 Hz, with busy processes loading the cores.

Per rate: the rig double (test/rig_double.py: BEST_EFFORT, ±0.5 ms jitter, no drops, no events) publishes
joint_states for ``--duration`` s; measured: measurements lost (published, never answered with an estimate),
latency from a measurement's publication to its estimate's arrival at the rig (a round trip through the
controller: p50, p99, max), and the controller's CPU (fraction of one core). The baseline, measured in the
same run under the same load: a bare rclpy ping-pong; latencies are also given as ratios to its round trip.

    python bench/bench_rig.py [--rates 200 500 1000] [--duration 20] [--busy 2]

Run it from ``./run.sh shell``. Prints one JSON line, then a table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _procs

ROOT = Path(__file__).resolve().parent.parent
RIG = ROOT / "test" / "rig_double.py"


def rig_run(rate: float, duration: float, logs: Path) -> dict:
    import numpy as np

    sys.path.insert(0, str(RIG.parent))
    from rig_double import rig_parameters

    from gyropto_ros.io.processes import ros_arguments, start

    controller = start("controller_node", *ros_arguments(rig_parameters()), log_path=logs / f"controller_{rate:g}.log")
    out = logs / f"rig_{rate:g}.json"
    try:
        subprocess.run([sys.executable, str(RIG), "--rate", str(rate), "--duration", str(duration), "--drop", "0",
                        "--out", str(out), "--controller-pid", str(controller.pid)],
                       check=True, timeout=duration + 120, stdout=open(logs / f"rig_{rate:g}.log", "ab"),
                       stderr=subprocess.STDOUT)
    finally:
        _procs.stop(controller)
    data = json.loads(out.read_text())
    published = {stamp: wall for wall, stamp, _ in data["samples"] if stamp is not None}
    answered = {}
    for wall, stamp, _ in data["estimates"]:
        answered.setdefault(stamp, wall)
    latency = np.array([answered[s] - w for s, w in published.items() if s in answered])
    diag = data["diagnostics"][-1][3] if data["diagnostics"] else {}
    return {"rate_hz": rate, "published": len(published), "lost": len(set(published) - set(answered)),
            "latency_p50_ms": 1e3 * _procs.quantile(latency, 0.5),
            "latency_p99_ms": 1e3 * _procs.quantile(latency, 0.99),
            "latency_max_ms": 1e3 * float(latency.max()) if latency.size else float("nan"),
            "controller_cpu_percent": 100.0 * data["controller_cpu_fraction"],
            "rejected": int(diag.get("rejected_measurements", -1)), "outliers": int(diag.get("outliers", -1)),
            "faults": int(diag.get("faults", -1))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rates", type=float, nargs="+", default=[200.0, 500.0, 1000.0])
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--busy", type=int, default=2, help="busy-loop processes running meanwhile (default 2)")
    p.add_argument("--pings", type=int, default=3000)
    args = p.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    loads = _procs.busy_loops(args.busy)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            logs = Path(tmp)
            pp = _procs.ping_pong(args.pings, logs)
            runs = [rig_run(rate, args.duration, logs) for rate in args.rates]
    finally:
        for proc in loads:
            proc.kill()
    for r in runs:
        r["latency_p50_over_ping_pong_rtt_p50"] = r["latency_p50_ms"] / pp["rtt_p50_ms"]
        r["latency_p99_over_ping_pong_rtt_p99"] = r["latency_p99_ms"] / pp["rtt_p99_ms"]
    result = {"date": time.strftime("%Y-%m-%d"), "busy_loops": args.busy, "duration_s": args.duration,
              "load_average_1min": os.getloadavg()[0], "ping_pong": pp, "rig": runs}
    print(json.dumps(result))
    print(f"\nping-pong (same run, {args.busy} busy loops): {pp['rate_hz']:.0f} round trips/s, RTT p50 "
          f"{pp['rtt_p50_ms']:.2f} ms, p99 {pp['rtt_p99_ms']:.2f} ms\n")
    print("| rate | published | lost | latency p50 / p99 / max [ms] | ÷ ping-pong RTT p50 / p99 | controller CPU |")
    print("|---|---|---|---|---|---|")
    for r in runs:
        print(f"| {r['rate_hz']:.0f} Hz | {r['published']} | {r['lost']} | {r['latency_p50_ms']:.2f} / "
              f"{r['latency_p99_ms']:.2f} / {r['latency_max_ms']:.1f} | "
              f"{r['latency_p50_over_ping_pong_rtt_p50']:.2f} / {r['latency_p99_over_ping_pong_rtt_p99']:.2f} | "
              f"{r['controller_cpu_percent']:.1f} % |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
