"""Exit drill: start a node, feed it as the closed loop would, stop it with SIGINT or SIGTERM, repeat.

Counts crashes (a signal death such as SIGSEGV, a hang, a traceback, an exit code other than 0) over many
exits of ``wave_node`` and ``controller_node`` while a feeder in this process publishes a 200 Hz ``/clock``
and ``joint_states`` and takes their output, and busy-loop processes load every core. For the
controller it also counts, per exit, whether the safe c_c reached the feeder after the signal.

    python scripts/exit_drill.py --exits 300 --nodes wave_node controller_node --busy 2

Run it from the built workspace (``./run.sh shell``). It prints a JSON summary and a table; the log of every
failed exit is kept in ``--logs`` (default ``log/exit_drill``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 230)))

SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM}
RATE = 200.0  # [Hz] /clock and joint_states
EXIT_TIMEOUT = 10.0  # [s] a node that takes longer to exit is a hang


class Feeder:
    """The closed loop's side of the node under test: /clock and joint_states out, its outputs in."""

    def __init__(self, namespace: str):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64
        from geometry_msgs.msg import PointStamped

        from gyropto_ros.io import contract

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        # named as the simulator it stands in for: the wave node waits for a subscriber of that name
        self.node = Node("sim_node", namespace=namespace, context=self.context)
        self.clock_pub = self.node.create_publisher(Clock, contract.CLOCK, contract.CLOCK_QOS)
        self.js_pub = self.node.create_publisher(JointState, contract.JOINT_STATES, contract.MEASUREMENT_PUBLISH)
        self.lock = threading.Lock()
        self.waves: dict[str, int] = {}  # by frame_id: each wave_node started gets its own
        self.commands: list[tuple[float, float]] = []  # (monotonic time, c_c)
        self.node.create_subscription(PointStamped, contract.WAVE_ELEVATION, self._on_wave, contract.WAVE_STREAM)
        self.node.create_subscription(Float64, contract.CC_COMMAND, self._on_command, contract.COMMAND)
        self.t = 0.0
        self.Clock, self.JointState = Clock, JointState
        self.node.create_timer(1.0 / RATE, self._tick)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin)
        self.thread.start()

    def _spin(self):
        while self.running:
            self.executor.spin_once(timeout_sec=0.05)

    def _on_wave(self, msg):
        with self.lock:
            self.waves[msg.header.frame_id] = self.waves.get(msg.header.frame_id, 0) + 1

    def _on_command(self, msg):
        with self.lock:
            self.commands.append((time.monotonic(), msg.data))

    def _tick(self):
        from gyropto_ros.io.convert import nanoseconds, set_stamp

        self.t += 1.0 / RATE
        stamp = self.Clock().clock
        set_stamp(stamp, nanoseconds(self.t))
        self.clock_pub.publish(self.Clock(clock=stamp))
        js = self.JointState()
        js.header.stamp = stamp
        js.name = ["float_pitch", "float_yaw", "ring", "spin_axis", "flywheel"]
        speed = 70.0
        js.position = [0.0, 0.0, math.remainder(speed / 22.54 * self.t, 2 * math.pi),
                       math.remainder(speed * self.t, 2 * math.pi), math.remainder(0.99 * speed * self.t, 2 * math.pi)]
        js.velocity = [0.0, 0.0, speed / 22.54, speed, 0.99 * speed]
        js.effort = [0.0] * 5
        self.js_pub.publish(js)

    def counts(self):
        with self.lock:
            return dict(self.waves), list(self.commands)

    def close(self):
        self.running = False
        self.thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        import rclpy

        rclpy.shutdown(context=self.context)


def busy_loops(n: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def node_arguments(name: str, tag: str) -> list[str]:
    from gyropto_ros.io.processes import ros_arguments

    if name == "wave_node":
        return ros_arguments({"use_sim_time": True, "frame_id": tag})
    return ros_arguments({})


def one_exit(feeder: Feeder, name: str, i: int, sig: str, log_path: Path, safe_cc: float) -> dict:
    from gyropto_ros.io.processes import start

    log_path.unlink(missing_ok=True)
    _, commands0 = feeder.counts()
    tag = f"exit_drill_{i}"
    proc = start(name, *node_arguments(name, tag), log_path=log_path)
    # up and working: this wave node streams, the controller answers
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and proc.poll() is None:
        waves, commands = feeder.counts()
        working = waves.get(tag, 0) > 10 if name == "wave_node" else len(commands) > len(commands0) + 10
        if working:
            break
        time.sleep(0.01)
    else:
        proc.kill()
        proc.wait()
        return {"node": name, "signal": sig, "outcome": "never worked", "code": proc.returncode}
    time.sleep(random.uniform(0.0, 0.5))  # a random phase of the node's loop
    t_signal = time.monotonic()
    proc.send_signal(SIGNALS[sig])
    try:
        code = proc.wait(timeout=EXIT_TIMEOUT)
        seconds = time.monotonic() - t_signal
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        code, seconds = None, EXIT_TIMEOUT
    time.sleep(0.05)  # the last command in flight reaches the feeder
    _, commands = feeder.counts()
    after = [cc for t, cc in commands[len(commands0):] if t >= t_signal]
    text = log_path.read_text(errors="replace")
    traceback = "Traceback" in text or "Fatal Python error" in text
    if code is None:
        outcome = "hang"
    elif code < 0:
        outcome = f"killed by {signal.Signals(-code).name}"
    elif traceback:
        outcome = "traceback"
    elif code != 0:
        outcome = f"exit {code}"
    else:
        outcome = "ok"
    row = {"node": name, "signal": sig, "outcome": outcome, "code": code, "seconds": round(seconds, 4)}
    if name == "controller_node":
        row["safe_cc_after_signal"] = bool(after) and abs(after[-1] - safe_cc) < 1e-12
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--exits", type=int, default=300,
                   help="exits per node (default 300), SIGINT and SIGTERM alternate")
    p.add_argument("--nodes", nargs="+", default=["wave_node", "controller_node"])
    p.add_argument("--busy", type=int, default=os.cpu_count() or 2, help="busy-loop processes (default: one per core)")
    p.add_argument("--logs", type=Path, default=Path("log/exit_drill"))
    p.add_argument("--json", type=Path, default=None, help="also write the summary here")
    args = p.parse_args(argv)

    from gyropto_ros.control import load_controller_config
    from gyropto_ros.io import contract

    safe_cc = load_controller_config().coupling_cc_safe
    args.logs.mkdir(parents=True, exist_ok=True)
    loads = busy_loops(args.busy)
    feeder = Feeder(contract.NAMESPACE)
    rows = []
    t0 = time.monotonic()
    try:
        for name in args.nodes:
            for i in range(args.exits):
                sig = "SIGINT" if i % 2 == 0 else "SIGTERM"
                log_path = args.logs / f"{name}.log"
                row = one_exit(feeder, name, i, sig, log_path, safe_cc)
                rows.append(row)
                if row["outcome"] != "ok":
                    keep = args.logs / f"{name}-{i:04d}-{sig}.log"
                    log_path.rename(keep)
                    row["log"] = str(keep)
                    print(f"[exit_drill] {name} #{i} {sig}: {row['outcome']} (log {keep})", flush=True)
                elif (i + 1) % 25 == 0:
                    print(f"[exit_drill] {name}: {i + 1}/{args.exits} exits, {time.monotonic() - t0:.0f} s", flush=True)
    finally:
        feeder.close()
        for proc in loads:
            proc.kill()
    summary = {}
    for name in args.nodes:
        for sig in SIGNALS:
            rs = [r for r in rows if r["node"] == name and r["signal"] == sig]
            if not rs:
                continue
            outcomes: dict[str, int] = {}
            for r in rs:
                outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
            secs = sorted(r["seconds"] for r in rs if "seconds" in r)
            entry = {"exits": len(rs), "ok": outcomes.get("ok", 0), "outcomes": outcomes,
                     "exit_seconds_p50": secs[len(secs) // 2] if secs else None,
                     "exit_seconds_max": secs[-1] if secs else None}
            if name == "controller_node":
                entry["safe_cc_delivered"] = sum(bool(r.get("safe_cc_after_signal")) for r in rs)
            summary[f"{name} {sig}"] = entry
    result = {"busy_loops": args.busy, "seconds": round(time.monotonic() - t0, 1), "summary": summary,
              "failures": [r for r in rows if r["outcome"] != "ok"]}
    print(json.dumps(result, indent=1))
    print("\n| node | signal | exits | ok | other outcomes | safe c_c delivered | exit p50 / max [s] |")
    print("|---|---|---|---|---|---|---|")
    for key, e in summary.items():
        name, sig = key.split()
        other = ", ".join(f"{k} {v}" for k, v in e["outcomes"].items() if k != "ok") or "none"
        safe = e.get("safe_cc_delivered", "n/a")
        print(f"| {name} | {sig} | {e['exits']} | {e['ok']} | {other} | {safe} | "
              f"{e['exit_seconds_p50']} / {e['exit_seconds_max']} |")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0 if not result["failures"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
