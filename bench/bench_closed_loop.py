#!/usr/bin/env python3
"""The closed loop of the real nodes over ROS: lockstep speed (figure 2 of docs/benchmarks.md) and real-time round trip,
jitter and CPU (figure 4).

``wave_node``, ``sim_node`` and ``controller_node`` (and ``bag_record`` with ``--record``) run as processes
started through the ament index by :class:`gyropto_ros.io.closed_loop.ClosedLoop`, with the parameters of
``config/`` (run it with ``./run.sh shell`` or after ``source install/setup.bash``):

1. **bare rclpy ping-pong** between two processes, measured in the same run (``_procs.ping_pong``): the
   limit of any lockstep loop of rclpy processes.
2. **contract floor**: the same lockstep exchange with no model, estimator or law (``contract_floor``): this
   process publishes what the sim publishes per period (joint_states with the coupling entry, /clock, sim/truth, power,
   contract QoS) and waits for the command; child processes take what the controller and the wave node take
   (/clock through use_sim_time) and answer with a command and an estimate. Its rate is the ceiling of a
   loop of rclpy processes with the contract's traffic: lockstep is also reported as a fraction of it.
3. **lockstep**, 200 Hz control, ``--duration`` s of sim time: control periods per wall second from the
   ``/clock`` seen by the ClosedLoop's observer (sim time advanced × control rate / wall time) over the
   run after a warm-up, as a fraction of the ping-pong rate (goal ≥ 50 %). CPU per node process (user +
   system from ``/proc/<pid>/stat`` over the same window, % of one core).
4. **real time**, ``mode: real_time`` at 200 Hz for ``--duration`` s, at normal priority and (``--priority``)
   under SCHED_FIFO: a probe process takes ``joint_states`` and ``cc_command`` with their DDS message info.
   Round trip = reception of a ``cc_command`` at the probe − the source timestamp (publication by the sim)
   of the ``joint_states`` it answers (the probe stands in for the sim as the command's reader; both
   timestamps are taken by the middleware, not by Python callbacks). Controller leg = the command's source
   timestamp − the joint_states' one. Period jitter and missed periods: the sim's own ``/diagnostics``
   (``lateness_p99_ms``, ``deadline_misses``), and the jitter of the joint_states source timestamps
   (|Δt − T|) as the probe sees them. CPU per node as above. Goals: round trip p99 ≤ 1.5 ms, jitter p99
   ≤ 1 ms, 0 missed, ≤ 15 % of a core per node. A **canary** process at the sim's priority sleeps 1 ms in a
   loop during the run and counts its own overruns beyond one period: the machine's stalls, which no node
   can avoid (the misses they explain are the machine's, not the loop's).

Prints one JSON line, then a table. ``--quick`` is a few-second run for the test suite.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import signal
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's gyropto_ros first
sys.path.insert(0, str(ROOT / "bench"))

import _procs  # noqa: E402

CONTROL_RATE = 200.0


# ---- the probe (a child process) ------------------------------------------------------------------------
def role_probe(out: Path) -> int:
    """Take joint_states and cc_command with their message info, and the nodes' last diagnostics; on SIGINT
    write them to ``out`` (JSON). It exits the way the nodes do (``run_node``): the signal ends the spin
    between callbacks, so a stop can never land inside a take and lose what was gathered."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from gyropto_ros.io import contract
    from gyropto_ros.io.convert import stamp_seconds
    from gyropto_ros.io.node_support import run_node
    from gyropto_ros.io.wait import NodePump

    js: list[tuple[int, int, float]] = []  # (source ns, received ns, stamp s)
    cc: list[tuple[int, int]] = []  # (source ns, received ns)
    diagnostics: dict[str, dict] = {}

    def on_joint_states(msg, info):
        js.append((info["source_timestamp"], info["received_timestamp"], stamp_seconds(msg.header.stamp)))

    def on_command(msg, info):
        cc.append((info["source_timestamp"], info["received_timestamp"]))

    def on_diagnostics(msg):
        for s in msg.status:
            diagnostics.setdefault(s.name, {}).update({kv.key: kv.value for kv in s.values})

    def build():
        node = rclpy.create_node("bench_probe", namespace=contract.NAMESPACE)
        node.create_subscription(JointState, contract.JOINT_STATES, on_joint_states,
                                 contract.MEASUREMENT_SUBSCRIBE)
        node.create_subscription(Float64, contract.CC_COMMAND, on_command, contract.COMMAND)
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diagnostics, contract.DIAGNOSTICS_QOS)
        return node

    def spin(node, stop):
        NodePump(node, stop=stop).spin()  # as lean as the nodes it watches: less of the 2 cores taken from them

    try:
        return run_node(build, spin=spin)
    finally:
        out.write_text(json.dumps({"joint_states": js, "cc_command": cc, "diagnostics": diagnostics}))


# ---- the contract's message pattern without computation (the floor of any lockstep loop of it) -----------
FLOOR_NAMESPACE = "bench_floor"
FLOOR_REPLY_TIMEOUT = 0.25  # [s] wall, the sim's command_timeout


def _floor_node(name: str, sim_time: bool):
    import rclpy
    from rclpy.parameter import Parameter

    rclpy.init()
    overrides = [Parameter("use_sim_time", value=True)] if sim_time else []
    return rclpy.create_node(name, namespace=FLOOR_NAMESPACE, parameter_overrides=overrides)


def role_floor_controller() -> int:
    """The controller's traffic, nothing else: takes joint_states and (use_sim_time) /clock;
    answers each joint_states with a Float64 command and a JointState estimate; NodePump like the node."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from gyropto_ros.io import contract
    from gyropto_ros.io.wait import NodePump

    node = _floor_node("floor_controller", sim_time=True)
    command = node.create_publisher(Float64, contract.CC_COMMAND, contract.COMMAND)
    estimate_pub = node.create_publisher(JointState, contract.CONTROLLER_ESTIMATE, contract.MEASUREMENT_PUBLISH)
    estimate = JointState(name=["spin_axis", "flywheel", "slip", "coupling"])

    def on_joint_states(msg):
        command.publish(Float64(data=msg.position[0]))
        estimate.header.stamp = msg.header.stamp
        estimate.position, estimate.velocity, estimate.effort = [0.0] * 4, msg.velocity[:4], msg.effort[:4]
        estimate_pub.publish(estimate)

    node.create_subscription(JointState, contract.JOINT_STATES, on_joint_states, contract.MEASUREMENT_SUBSCRIBE)
    try:
        NodePump(node).spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    return 0


def role_floor_wave() -> int:
    """The wave node's traffic in lockstep: takes every /clock (use_sim_time), publishes nothing."""
    import rclpy

    from gyropto_ros.io.wait import NodePump

    node = _floor_node("floor_wave", sim_time=True)
    try:
        NodePump(node).spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    return 0


def contract_floor(periods: int, logs: Path) -> dict:
    """Lockstep over the contract's messages with no model, estimator or law: this process publishes what the
    sim publishes per period (joint_states and sim/truth with the coupling entry, /clock, generator power, the
    same QoS) and
    waits for the command (SubscriptionPump, as the sim); children stand in for the controller and the wave
    node's /clock. Periods per second = the ceiling of a lockstep loop of rclpy processes with this traffic."""
    import numpy as np
    import rclpy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from gyropto_ros.io import contract
    from gyropto_ros.io.convert import set_stamp
    from gyropto_ros.io.wait import SubscriptionPump

    children = [_procs.child(__file__, role, log=logs / f"{role}.log") for role in ("floor_controller", "floor_wave")]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("floor_sim", namespace=FLOOR_NAMESPACE, context=ctx,
                             start_parameter_services=False)
    pubs = {"js": node.create_publisher(JointState, contract.JOINT_STATES, contract.MEASUREMENT_PUBLISH),
            "clock": node.create_publisher(Clock, contract.CLOCK, contract.CLOCK_QOS),
            "truth": node.create_publisher(JointState, contract.SIM_TRUTH, contract.MEASUREMENT_PUBLISH),
            "power": node.create_publisher(Float64, contract.GENERATOR_POWER, contract.MEASUREMENT_PUBLISH)}
    got = []
    sub = node.create_subscription(Float64, contract.CC_COMMAND, lambda m: got.append(m.data), contract.COMMAND)
    pump = SubscriptionPump(ctx, [sub])
    names = [*contract.JOINT_NAMES, contract.COUPLING]
    js, truth = JointState(name=names), JointState(name=names)
    x = np.linspace(0.1, 0.6, 6)

    def period(k: int) -> None:
        t = Clock().clock
        set_stamp(t, 5_000_000 * k)
        got.clear()
        js.header.stamp = truth.header.stamp = t
        js.position = js.velocity = js.effort = (x + k).tolist()
        pubs["js"].publish(js)
        pubs["clock"].publish(Clock(clock=t))
        truth.position = truth.velocity = truth.effort = (x - k).tolist()
        pubs["truth"].publish(truth)
        pubs["power"].publish(Float64(data=float(k)))
        deadline = time.monotonic() + FLOOR_REPLY_TIMEOUT
        while not got:  # joint_states is taken best effort: a lost one costs a timeout, as in the sim
            if time.monotonic() > deadline:
                timeouts.append(k)
                return
            pump.spin_once(FLOOR_REPLY_TIMEOUT)

    timeouts: list[int] = []
    try:
        deadline = time.monotonic() + 30
        while (sub.get_publisher_count() < 1 or pubs["js"].get_subscription_count() < 1
               or pubs["clock"].get_subscription_count() < 2) and time.monotonic() < deadline:
            time.sleep(0.05)
        for k in range(200):  # warm-up
            period(k)
        timeouts.clear()
        t0 = time.perf_counter()
        for k in range(200, 200 + periods):
            period(k)
        wall = time.perf_counter() - t0
        if len(timeouts) > periods // 100:
            raise RuntimeError(f"contract floor: {len(timeouts)} of {periods} periods without a reply: see {logs}")
        return {"periods": periods, "periods_per_s": periods / wall, "reply_timeouts": len(timeouts)}
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        for child in children:
            _procs.stop(child)


def role_canary(out: Path, priority: int) -> int:
    """The machine's own wake-up stalls: sleep 1 ms in a loop (SCHED_FIFO ``priority`` if > 0) until SIGINT;
    writes the overruns > 1 period (5 ms) with their monotonic times."""
    if priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    over, n = [], 0
    while not stop:
        t0 = time.monotonic()
        time.sleep(0.001)
        dt = time.monotonic() - t0
        n += 1
        if dt > 1.0 / CONTROL_RATE:
            over.append((t0, dt))
    out.write_text(json.dumps({"sleeps": n, "overruns": over}))
    return 0


# ---- helpers --------------------------------------------------------------------------------------------
def cpu_snapshot(loop) -> dict[str, float]:
    snap = {}
    for name, proc in loop.procs.items():
        try:
            snap[name] = _procs.cpu_seconds(proc.pid)
        except (FileNotFoundError, ProcessLookupError):
            pass
    t = os.times()
    snap["bench (observer)"] = t.user + t.system
    return snap


def cpu_percent(before: dict, after: dict, wall: float) -> dict[str, float]:
    return {k: 100.0 * (after[k] - before[k]) / wall for k in before if k in after}


def run_loop(mode: str, duration: float, warmup: float, logs: Path, record: bool, priority: int = 0,
             probe: bool = False) -> dict:
    """One closed-loop run; the window is sim time [warmup, warmup + duration]."""
    from gyropto_ros.io.closed_loop import ClosedLoop

    tag = f"{mode}{priority or ''}"
    probe_out = logs / f"probe_{tag}.json"
    probe_proc = canary = None
    canary_out = logs / f"canary_{tag}.json"
    if probe:
        probe_proc = _procs.child(__file__, "probe", "--out", str(probe_out), log=logs / f"probe_{tag}.log")
        canary = _procs.child(__file__, "canary", "--out", str(canary_out), "--priority", str(priority),
                        log=logs / f"canary_{tag}.log")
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
        for child in (probe_proc, canary):
            if child is not None:
                _procs.stop(child)
    wall = wall1 - wall0
    if not sim1 > sim0:
        raise RuntimeError(f"{tag}: no sim time advanced between the observer's samples ({sim0:.3f} s): the "
                           f"window [{warmup}, {t_end}] s passed before the observer saw it; use a longer run")
    result = {"mode": mode, "real_time_priority": int(priority), "record": record, "duration": duration,
              "warmup": warmup, "wall_s": wall, "sim_s": sim1 - sim0,
              "periods_per_s": (sim1 - sim0) * CONTROL_RATE / wall, "real_time_factor": (sim1 - sim0) / wall,
              "cpu_percent_of_core": cpu_percent(cpu0, cpu1, wall)}
    if probe:
        if not probe_out.exists():
            raise RuntimeError(f"{tag}: the probe wrote no {probe_out.name}: "
                               f"{(logs / f'probe_{tag}.log').read_text()[-2000:]}")
        result.update(analyze_probe(json.loads(probe_out.read_text()), warmup, t_end))
        c = json.loads(canary_out.read_text())
        stalls = [dt for _, dt in c["overruns"]]
        result["canary"] = {"sleeps": c["sleeps"], "overruns_over_period": len(stalls),
                            "missed_periods": int(sum(int(dt * CONTROL_RATE) for dt in stalls)),
                            "max_ms": 1e3 * max(stalls, default=0.0)}
    return result


def analyze_probe(data: dict, t0: float, t1: float) -> dict:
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
        "round_trip_p50_ms": _procs.quantile(rtt, 0.5), "round_trip_p99_ms": _procs.quantile(rtt, 0.99),
        "round_trip_max_ms": float(rtt.max()) if rtt.size else float("nan"),
        "controller_leg_p50_ms": _procs.quantile(leg, 0.5), "controller_leg_p99_ms": _procs.quantile(leg, 0.99),
        "publication_jitter_p99_ms": _procs.quantile(jitter, 0.99),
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
    p.add_argument("--role", choices=("probe", "floor_controller", "floor_wave", "canary"), help=argparse.SUPPRESS)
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
    p.add_argument("--quick", action="store_true",
                   help="tiny run: lockstep 20 s, real time 4 s, 2 s warm-up, 500 pings, no SCHED_FIFO")
    p.add_argument("--floor-periods", type=int, default=10000, help="periods of the contract-traffic floor")
    args = p.parse_args(argv)
    _procs.ros_environment()
    if args.role == "probe":
        return role_probe(args.out)
    if args.role == "floor_controller":
        return role_floor_controller()
    if args.role == "floor_wave":
        return role_floor_wave()
    if args.role == "canary":
        return role_canary(args.out, args.priority)
    if args.quick:
        args.duration, args.warmup, args.pings, args.priority, args.floor_periods = 4.0, 2.0, 500, 0, 500
    # lockstep runs at 5-7x real time: a few seconds of sim time can pass before start() returns (it waits
    # until the observer sees each node in the graph), so the quick lockstep run is longer
    lockstep_duration = max(args.duration, 20.0) if args.quick else args.duration

    result = {"bench": "closed_loop", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "machine": platform.node(), "cpus": os.cpu_count(), "load_average_start": os.getloadavg()[0],
              "record": args.record}
    with tempfile.TemporaryDirectory(prefix="bench_closed_loop_") as tmp:
        logs = Path(tmp)
        pp = _procs.ping_pong(args.pings, logs)
        result["ping_pong"] = pp
        if not args.skip_lockstep:
            floor = result["contract_floor"] = contract_floor(args.floor_periods, logs)
            floor["fraction_of_ping_pong"] = floor["periods_per_s"] / pp["rate_hz"]
            lock = run_loop("lockstep", lockstep_duration, args.warmup, logs, args.record)
            lock["fraction_of_ping_pong"] = lock["periods_per_s"] / pp["rate_hz"]
            lock["fraction_of_contract_floor"] = lock["periods_per_s"] / floor["periods_per_s"]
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
        floor, lock = result["contract_floor"], result["lockstep"]
        print(f"| contract traffic, no computation (the floor) | {floor['periods_per_s']:.0f} periods/s = "
              f"{100 * floor['fraction_of_ping_pong']:.0f} % of ping-pong |")
        print(f"| lockstep 200 Hz, wave + sim + controller{' + recorder' if args.record else ''}, "
              f"{lock['duration']:g} s sim | {lock['periods_per_s']:.0f} periods/s = RTF "
              f"{lock['real_time_factor']:.2f} = {100 * lock['fraction_of_ping_pong']:.0f} % of ping-pong "
              f"(goal ≥ 50 %) = {100 * lock['fraction_of_contract_floor']:.0f} % of the floor; "
              f"CPU {_cpu_text(lock)} |")
    for key in ("real_time", "real_time_fifo"):
        r = result.get(key)
        if r is None:
            continue
        how = f"SCHED_FIFO {r['real_time_priority']}" if r["real_time_priority"] else "normal priority"
        print(f"| real time 200 Hz, {r['duration']:g} s, {how} | round trip p50 {r['round_trip_p50_ms']:.3f} ms, "
              f"p99 {r['round_trip_p99_ms']:.3f} ms (controller leg p50 {r['controller_leg_p50_ms']:.3f}, p99 "
              f"{r['controller_leg_p99_ms']:.3f}); lateness p99 {r['lateness_p99_ms']:.3f} ms, max "
              f"{r['lateness_max_ms']:.2f} ms, {r['deadline_misses']} missed; publication jitter p99 "
              f"{r['publication_jitter_p99_ms']:.3f} ms; CPU {_cpu_text(r)}; machine stalls (canary at the "
              f"same priority): {r['canary']['overruns_over_period']} sleeps over 5 ms, max "
              f"{r['canary']['max_ms']:.1f} ms, {r['canary']['missed_periods']} periods lost |")
    return 0 if math.isfinite(pp["rate_hz"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
