#!/usr/bin/env python3
"""Speed of sim_node: lockstep real-time factor against a trivial responder, and real-time period jitter.

Every node runs as its own process, started through the ament index as ``ros2 run`` would (run it with
``./run.sh shell`` or after ``source install/setup.bash``):

1. **bare rclpy ping-pong**: this process publishes a Float64 and waits (``spin_once``) for the echo of a
   ``--role pong`` child; the round-trip rate [1/s] is the limit any lockstep loop of rclpy processes has.
2. **lockstep**: ``wave_node`` (``use_sim_time``, preset ``two_harmonic``) → ``sim_node`` (lockstep, 200 Hz,
   4-DOF) ↔ a ``--role responder`` child that answers each ``joint_states`` with one ``cc_command``. The
   responder times the ``joint_states`` it receives: periods/s, real-time factor (sim s per wall s), and
   that rate as a fraction of the ping-pong rate (goal ≥ 50 %).
3. **real time**: the same with ``mode: real_time`` at 200 Hz: the sim's own lateness of each publication
   after its deadline (from its ``/diagnostics``: p99, max, deadline misses = more than one period late)
   and the inter-arrival times at the responder (p99 of |Δt − T|). Goal: p99 ≤ 1 ms, no missed periods
   in 60 s.

Prints one JSON line, then a table. ``--smoke`` is a quick run for the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's gyropto_ros first
sys.path.insert(0, str(ROOT / "bench"))

import _procs  # noqa: E402


# ---- child roles ----------------------------------------------------------------------------------------
def role_responder(out: Path) -> int:
    """Answer each joint_states with one cc_command; on SIGINT write the arrival times and the last
    simulator diagnostics to ``out`` (JSON). ``out`` with the suffix ``.ready`` appears once its
    subscriptions and publisher exist. It exits as the nodes do (``run_node``: the stop between callbacks)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from gyropto_ros.io import contract
    from gyropto_ros.io.convert import stamp_seconds
    from gyropto_ros.io.node_support import run_node
    from gyropto_ros.io.wait import NodePump

    arrivals: list[float] = []
    stamps: list[float] = []
    diagnostics: dict = {}
    reply = Float64(data=0.052)

    def build():
        node = rclpy.create_node("bench_responder", namespace=contract.NAMESPACE)
        pub = node.create_publisher(Float64, contract.CC_COMMAND, contract.COMMAND)

        def on_joint_states(msg):
            pub.publish(reply)
            arrivals.append(time.monotonic())
            stamps.append(stamp_seconds(msg.header.stamp))

        def on_diagnostics(msg):
            for s in msg.status:
                if s.name.rsplit("/", 1)[-1] == "sim_node":
                    diagnostics.update({kv.key: kv.value for kv in s.values})

        node.create_subscription(JointState, contract.JOINT_STATES, on_joint_states,
                                 contract.MEASUREMENT_SUBSCRIBE)
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diagnostics, contract.DIAGNOSTICS_QOS)
        ready_file(out).touch()
        return node

    try:
        return run_node(build, spin=lambda node, stop: NodePump(node, stop=stop).spin())
    finally:
        out.write_text(json.dumps({"arrivals": arrivals, "stamps": stamps, "diagnostics": diagnostics}))


def ready_file(out: Path) -> Path:
    return out.with_suffix(".ready")


# ---- measurements ---------------------------------------------------------------------------------------
def sim_run(mode: str, duration: float, logs: Path, priority: int = 0) -> dict:
    import numpy as np

    from gyropto_ros.io.processes import ros_arguments, start, wait_until

    tag = f"{mode}{priority or ''}"
    out = logs / f"responder_{tag}.json"
    responder = _procs.child(__file__, "responder", "--out", str(out), log=logs / f"responder_{tag}.log")
    wave = start("wave_node", *ros_arguments({"use_sim_time": True, "preset": "two_harmonic"}),
                 log_path=logs / f"wave_{tag}.log")
    # the sim starts once the responder is there: under load its start-up can take longer than the run
    if not wait_until(ready_file(out).exists, 60.0, proc=responder):
        for proc in (responder, wave):
            _procs.stop(proc)
        raise RuntimeError(f"the responder ({tag}) never became ready: "
                           f"{(logs / f'responder_{tag}.log').read_text()[-2000:]}")
    sim = start("sim_node", *ros_arguments({"mode": mode, "duration": float(duration),
                                            "real_time_priority": int(priority)}),
                log_path=logs / f"sim_{tag}.log")
    try:
        code = sim.wait(timeout=60 + 5 * duration)
    except subprocess.TimeoutExpired:
        _procs.stop(sim)
        code = None
    time.sleep(0.5)
    _procs.stop(responder)
    _procs.stop(wave)
    if code != 0:
        raise RuntimeError(f"sim_node ({tag}) exit {code}: {(logs / f'sim_{tag}.log').read_text()[-2000:]}")
    data = json.loads(out.read_text())
    arrivals, stamps, diag = np.array(data["arrivals"]), np.array(data["stamps"]), data["diagnostics"]
    period = 0.005
    n = arrivals.size
    wall = float(arrivals[-1] - arrivals[0])
    result = {"mode": mode, "real_time_priority": priority, "duration": duration, "samples": int(n), "wall_s": wall,
              "periods_per_s": float((n - 1) / wall), "real_time_factor": float((stamps[-1] - stamps[0]) / wall),
              "command_timeouts": int(diag.get("command_timeouts", -1))}
    if mode == "real_time":
        d = np.diff(arrivals)
        result.update({
            "lateness_p99_ms": float(diag.get("lateness_p99_ms", "nan")),
            "lateness_max_ms": float(diag.get("lateness_max_ms", "nan")),
            "deadline_misses": int(diag.get("deadline_misses", -1)),
            "arrival_jitter_p99_ms": 1e3 * _procs.quantile(np.abs(d - period), 0.99),
            "arrival_jitter_max_ms": float(1e3 * np.max(np.abs(d - period))),
            "arrival_gaps_over_2T": int(np.sum(d > 2 * period)),
        })
    return result


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--role", choices=("responder",), help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    p.add_argument("--pings", type=int, default=5000, help="ping-pong round trips")
    p.add_argument("--lockstep-duration", type=float, default=30.0, help="sim seconds in lockstep")
    p.add_argument("--real-time-duration", type=float, default=60.0, help="seconds in real time")
    p.add_argument("--priority", type=int, default=50,
                   help="also run real time at this SCHED_FIFO priority (real_time_priority); 0 = skip")
    p.add_argument("--smoke", action="store_true", help="tiny run (500 pings, 1 s lockstep, 2 s real time)")
    args = p.parse_args(argv)
    _procs.ros_environment()
    if args.role == "responder":
        return role_responder(args.out)
    if args.smoke:
        args.pings, args.lockstep_duration, args.real_time_duration, args.priority = 500, 1.0, 2.0, 0

    with tempfile.TemporaryDirectory(prefix="bench_sim_") as tmp:
        logs = Path(tmp)
        pp = _procs.ping_pong(args.pings, logs)
        lock = sim_run("lockstep", args.lockstep_duration, logs)
        rt = sim_run("real_time", args.real_time_duration, logs)
        rt_fifo = sim_run("real_time", args.real_time_duration, logs, priority=args.priority) if args.priority else None
    lock["fraction_of_ping_pong"] = lock["periods_per_s"] / pp["rate_hz"]
    result = {"bench": "sim", "date": time.strftime("%Y-%m-%d"), "machine": platform.node(),
              "cpus": os.cpu_count(), "load_average": os.getloadavg()[0], "ping_pong": pp, "lockstep": lock,
              "real_time": rt, "real_time_fifo": rt_fifo}
    print(json.dumps(result))
    print(f"| ping-pong rate | {pp['rate_hz']:.0f} /s (RTT p50 {pp['rtt_p50_ms']:.2f} ms, "
          f"p99 {pp['rtt_p99_ms']:.2f} ms) |")
    print(f"| lockstep 200 Hz | {lock['periods_per_s']:.0f} periods/s = RTF {lock['real_time_factor']:.2f} = "
          f"{100 * lock['fraction_of_ping_pong']:.0f} % of ping-pong (goal ≥ 50 %) |")
    for r in (rt, rt_fifo):
        if r is None:
            continue
        how = f"SCHED_FIFO {r['real_time_priority']}" if r["real_time_priority"] else "normal priority"
        print(f"| real time 200 Hz, {r['duration']:g} s, {how} | lateness p99 {r['lateness_p99_ms']:.3f} ms, max "
              f"{r['lateness_max_ms']:.2f} ms, {r['deadline_misses']} missed; arrival jitter p99 "
              f"{r['arrival_jitter_p99_ms']:.3f} ms (goal p99 ≤ 1 ms, 0 missed) |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
