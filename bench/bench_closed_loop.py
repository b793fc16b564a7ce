#!/usr/bin/env python3
"""The closed loop of the real nodes over ROS: lockstep speed (issue 9, figure 2) and real-time round trip,
jitter and CPU (figure 4).

``wave_node``, ``sim_node`` and ``controller_node`` (and ``bag_record`` with ``--record``) run as processes
started through the ament index by :class:`gyropto_ros.io.closed_loop.ClosedLoop`, with the parameters of
``config/`` (run it with ``./run.sh shell`` or after ``source install/setup.bash``):

1. **bare rclpy ping-pong** between two processes, measured in the same run (``bench_sim.ping_pong``): the
   limit of any lockstep loop of rclpy processes.
2. **lockstep**, 200 Hz control, ``--duration`` s of sim time: control periods per wall second from the
   ``/clock`` seen by the ClosedLoop's observer (sim time advanced × control rate / wall time) over the
   run after a warm-up, as a fraction of the ping-pong rate (goal ≥ 50 %). CPU per node process (user +
   system from ``/proc/<pid>/stat`` over the same window, % of one core).
3. **real time**, ``mode: real_time`` at 200 Hz for ``--duration`` s, at normal priority and (``--priority``)
   under SCHED_FIFO: a probe process takes ``joint_states`` and ``cc_command`` with their DDS message info.
   Round trip = reception of a ``cc_command`` at the probe − the source timestamp (publication by the sim)
   of the ``joint_states`` it answers (the probe stands in for the sim as the command's reader; both
   timestamps are taken by the middleware, not by Python callbacks). Controller leg = the command's source
   timestamp − the joint_states' one. Period jitter and missed periods: the sim's own ``/diagnostics``
   (``lateness_p99_ms``, ``deadline_misses``), and the jitter of the joint_states source timestamps
   (|Δt − T|) as the probe sees them. CPU per node as above. Goals: round trip p99 ≤ 1.5 ms, jitter p99
   ≤ 1 ms, 0 missed, ≤ 15 % of a core per node.

Prints one JSON line, then a table. ``--quick`` is a few-second run for the test suite.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# DDS isolated from whatever else runs on the machine (as the tests do): localhost, a domain of our own
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's gyropto_ros first
sys.path.insert(0, str(ROOT / "bench"))

from bench_sim import ping_pong  # noqa: E402  (the same ping-pong as bench_sim, measured in this run)

CONTROL_RATE = 200.0
TICK = os.sysconf("SC_CLK_TCK")


# ---- the probe (a child process) ------------------------------------------------------------------------
def role_probe(out: Path) -> int:
    """Take joint_states and cc_command with their message info, and the nodes' last diagnostics; on SIGINT
    write them to ``out`` (JSON)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from gyropto_ros.io import contract

    rclpy.init()
    node = rclpy.create_node("bench_probe", namespace=contract.NAMESPACE)
    js: list[tuple[int, int, float]] = []  # (source ns, received ns, stamp s)
    cc: list[tuple[int, int]] = []  # (source ns, received ns)
    diagnostics: dict[str, dict] = {}

    def on_joint_states(msg, info):
        js.append((info["source_timestamp"], info["received_timestamp"],
                   msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec))

    def on_command(msg, info):
        cc.append((info["source_timestamp"], info["received_timestamp"]))

    def on_diagnostics(msg):
        for s in msg.status:
            diagnostics.setdefault(s.name, {}).update({kv.key: kv.value for kv in s.values})

    node.create_subscription(JointState, contract.JOINT_STATES, on_joint_states, contract.MEASUREMENT_SUBSCRIBE)
    node.create_subscription(Float64, contract.CC_COMMAND, on_command, contract.COMMAND)
    node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diagnostics, contract.DIAGNOSTICS_QOS)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    out.write_text(json.dumps({"joint_states": js, "cc_command": cc, "diagnostics": diagnostics}))
    return 0


# ---- helpers --------------------------------------------------------------------------------------------
def cpu_seconds(pid: int) -> float:
    """user + system time of a process [s] (``/proc/<pid>/stat`` fields 14 and 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def cpu_snapshot(loop) -> dict[str, float]:
    snap = {}
    for name, proc in loop.procs.items():
        try:
            snap[name] = cpu_seconds(proc.pid)
        except (FileNotFoundError, ProcessLookupError):
            pass
    t = os.times()
    snap["bench (observer)"] = t.user + t.system
    return snap


def cpu_percent(before: dict, after: dict, wall: float) -> dict[str, float]:
    return {k: 100.0 * (after[k] - before[k]) / wall for k in before if k in after}


def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _q(x, q: float) -> float:
    import numpy as np

    return float(np.quantile(x, q)) if len(x) else float("nan")


def run_loop(mode: str, duration: float, warmup: float, logs: Path, record: bool, priority: int = 0,
             probe: bool = False) -> dict:
    """One closed-loop run; the window is sim time [warmup, warmup + duration]."""
    from gyropto_ros.io.closed_loop import ClosedLoop

    tag = f"{mode}{priority or ''}"
    probe_out = logs / f"probe_{tag}.json"
    probe_proc = None
    if probe:
        probe_proc = subprocess.Popen([sys.executable, __file__, "--role", "probe", "--out", str(probe_out)],
                                      stdout=open(logs / f"probe_{tag}.log", "ab"), stderr=subprocess.STDOUT,
                                      start_new_session=True)
    t_end = warmup + duration
    sim = {"mode": mode, "real_time_priority": int(priority)}
    loop = ClosedLoop(logs / tag, preset="two_harmonic", duration=t_end + 0.5, record=record,
                      overrides={"sim_node": sim})
    try:
        time.sleep(1.0 if probe else 0.0)  # the probe discovers the graph before the sim starts
        loop.start()
        if not loop.wait_sim_time(warmup, wall_timeout=60 + 10 * warmup):
            raise RuntimeError(f"{tag}: sim time {loop.sim_time:.2f} s never reached the warm-up {warmup} s: "
                               f"{loop.log('sim_node').read_text()[-2000:]}")
        wall0, sim0, cpu0 = time.monotonic(), loop.sim_time, cpu_snapshot(loop)
        if not loop.wait_sim_time(t_end, wall_timeout=60 + 10 * duration):
            raise RuntimeError(f"{tag}: sim time stopped at {loop.sim_time:.2f} s")
        wall1, sim1, cpu1 = time.monotonic(), loop.sim_time, cpu_snapshot(loop)
        code = loop.wait_sim_exit(wall_timeout=30)
        if code != 0:
            raise RuntimeError(f"{tag}: sim_node exit {code}")
        time.sleep(0.5)
        loop.stop()
    finally:
        loop.close()
        if probe_proc is not None:
            _stop(probe_proc)
    wall = wall1 - wall0
    result = {"mode": mode, "real_time_priority": int(priority), "record": record, "duration": duration,
              "warmup": warmup, "wall_s": wall, "sim_s": sim1 - sim0,
              "periods_per_s": (sim1 - sim0) * CONTROL_RATE / wall, "real_time_factor": (sim1 - sim0) / wall,
              "cpu_percent_of_core": cpu_percent(cpu0, cpu1, wall)}
    if probe:
        result.update(analyse_probe(json.loads(probe_out.read_text()), warmup, t_end))
    return result


def analyse_probe(data: dict, t0: float, t1: float) -> dict:
    import numpy as np

    js = np.array(data["joint_states"], dtype=float).reshape(-1, 3)
    cc = np.array(data["cc_command"], dtype=float).reshape(-1, 2)
    js = js[np.argsort(js[:, 0])]
    cc = cc[np.argsort(cc[:, 0])]
    # each command answers the newest joint_states published before it; only the first command per sample
    idx = np.searchsorted(js[:, 0], cc[:, 0]) - 1
    ok = idx >= 0
    idx, cc = idx[ok], cc[ok]
    first = np.r_[True, np.diff(idx) > 0]
    idx, cc = idx[first], cc[first]
    in_window = (js[idx, 2] >= t0) & (js[idx, 2] <= t1)
    idx, cc = idx[in_window], cc[in_window]
    rtt = 1e-6 * (cc[:, 1] - js[idx, 0])  # [ms]
    leg = 1e-6 * (cc[:, 0] - js[idx, 0])
    win = js[(js[:, 2] >= t0) & (js[:, 2] <= t1)]
    d = 1e-6 * np.diff(win[:, 0])  # [ms] between publications
    jitter = np.abs(d - 1e3 / CONTROL_RATE)
    sim_diag = next((v for k, v in data["diagnostics"].items() if "sim_node" in k), {})
    return {
        "samples": int(win.shape[0]), "answered": int(rtt.size),
        "round_trip_p50_ms": _q(rtt, 0.5), "round_trip_p99_ms": _q(rtt, 0.99),
        "round_trip_max_ms": float(rtt.max()) if rtt.size else float("nan"),
        "controller_leg_p50_ms": _q(leg, 0.5), "controller_leg_p99_ms": _q(leg, 0.99),
        "publication_jitter_p99_ms": _q(jitter, 0.99),
        "publication_jitter_max_ms": float(jitter.max()) if jitter.size else float("nan"),
        "publication_gaps_over_2T": int(np.sum(d > 2e3 / CONTROL_RATE)),
        "lateness_p99_ms": float(sim_diag.get("lateness_p99_ms", "nan")),
        "lateness_max_ms": float(sim_diag.get("lateness_max_ms", "nan")),
        "deadline_misses": int(sim_diag.get("deadline_misses", -1)),
        "command_timeouts": int(sim_diag.get("command_timeouts", -1)),
    }


def _cpu_text(r: dict) -> str:
    return ", ".join(f"{k.replace('_node', '')} {v:.1f} %" for k, v in r["cpu_percent_of_core"].items())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--role", choices=("probe",), help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    p.add_argument("--duration", type=float, default=60.0,
                   help="measured seconds: of sim time in lockstep, of wall time in real time")
    p.add_argument("--warmup", type=float, default=2.0, help="sim seconds left out at the start")
    p.add_argument("--pings", type=int, default=5000, help="ping-pong round trips")
    p.add_argument("--priority", type=int, default=50,
                   help="also run real time at this SCHED_FIFO priority (real_time_priority); 0 = skip")
    p.add_argument("--record", action="store_true", help="run bag_record too (all topics)")
    p.add_argument("--skip-lockstep", action="store_true")
    p.add_argument("--skip-real-time", action="store_true")
    p.add_argument("--quick", action="store_true", help="tiny run: 3 s, 1 s warm-up, 500 pings, no SCHED_FIFO")
    args = p.parse_args(argv)
    if args.role == "probe":
        return role_probe(args.out)
    if args.quick:
        args.duration, args.warmup, args.pings, args.priority = 3.0, 1.0, 500, 0

    result = {"bench": "closed_loop", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "machine": platform.node(), "cpus": os.cpu_count(), "load_average_start": os.getloadavg()[0],
              "record": args.record}
    with tempfile.TemporaryDirectory(prefix="bench_closed_loop_") as tmp:
        logs = Path(tmp)
        pp = ping_pong(args.pings, logs)
        result["ping_pong"] = pp
        if not args.skip_lockstep:
            lock = run_loop("lockstep", args.duration, args.warmup, logs, args.record)
            lock["fraction_of_ping_pong"] = lock["periods_per_s"] / pp["rate_hz"]
            result["lockstep"] = lock
        if not args.skip_real_time:
            result["real_time"] = run_loop("real_time", args.duration, args.warmup, logs, args.record, probe=True)
            if args.priority:
                result["real_time_fifo"] = run_loop("real_time", args.duration, args.warmup, logs, args.record,
                                                    priority=args.priority, probe=True)
    result["load_average_end"] = os.getloadavg()[0]
    print(json.dumps(result))
    print(f"| ping-pong rate | {pp['rate_hz']:.0f} /s (RTT p50 {pp['rtt_p50_ms']:.2f} ms, "
          f"p99 {pp['rtt_p99_ms']:.2f} ms) |")
    if "lockstep" in result:
        lock = result["lockstep"]
        print(f"| lockstep 200 Hz, wave + sim + controller{' + recorder' if args.record else ''}, "
              f"{lock['duration']:g} s sim | {lock['periods_per_s']:.0f} periods/s = RTF "
              f"{lock['real_time_factor']:.2f} = {100 * lock['fraction_of_ping_pong']:.0f} % of ping-pong "
              f"(goal ≥ 50 %); CPU {_cpu_text(lock)} |")
    for key in ("real_time", "real_time_fifo"):
        r = result.get(key)
        if r is None:
            continue
        how = f"SCHED_FIFO {r['real_time_priority']}" if r["real_time_priority"] else "normal priority"
        print(f"| real time 200 Hz, {r['duration']:g} s, {how} | round trip p50 {r['round_trip_p50_ms']:.3f} ms, "
              f"p99 {r['round_trip_p99_ms']:.3f} ms (controller leg p50 {r['controller_leg_p50_ms']:.3f}, p99 "
              f"{r['controller_leg_p99_ms']:.3f}); lateness p99 {r['lateness_p99_ms']:.3f} ms, max "
              f"{r['lateness_max_ms']:.2f} ms, {r['deadline_misses']} missed; publication jitter p99 "
              f"{r['publication_jitter_p99_ms']:.3f} ms; CPU {_cpu_text(r)} |")
    return 0 if math.isfinite(pp["rate_hz"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
