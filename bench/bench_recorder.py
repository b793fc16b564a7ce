#!/usr/bin/env python3
"""What the bag recorder keeps up with.

- ``writer_rate``: the bag writer alone (``io.bags.BagWriter``, rosbags MCAP), serialized
  sensor_msgs/JointState of the contract's five joints, messages per second;
- ``record_200hz``: a ``bag_record`` process recording a lockstep-like load (joint_states, sim/truth,
  controller/estimate, generator/power, cc_command at 200 Hz each) published by this
  process for ``--duration`` s: messages lost (bag count vs published count) and the recorder's CPU
  use (user + system time over the recording, from /proc);
- ``record_burst``: the same recorder against joint_states at ``--burst-rate`` Hz: lost messages.

Prints one JSON line, then a table. Run it from ``./run.sh shell`` (the package must be built and
sourced: the recorder is started through the ament index). ``--duration 2`` is a quick smoke run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's gyropto_ros first
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _procs  # noqa: E402


def writer_rate(n: int, folder: Path) -> float:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from gyropto_ros.io import bags, contract

    data = serialize_message(JointState(name=list(contract.JOINT_NAMES), position=[0.1] * 5, velocity=[1.0] * 5,
                                        effort=[0.0] * 5))
    w = bags.BagWriter(folder / "writer")
    w.add_topic("/gyropto/joint_states", "sensor_msgs/msg/JointState", [contract.MEASUREMENT_PUBLISH])
    t0 = time.perf_counter()
    for k in range(n):
        w.write("/gyropto/joint_states", k * 5_000_000, data)
    w.close()
    return n / (time.perf_counter() - t0)


def record(node, folder: Path, name: str, topics: dict, rate: float, duration: float, depth: int = 0) -> dict:
    """Publish each of ``topics`` ({relative name: message}) at ``rate`` Hz for ``duration`` s into a
    bag_record process; returns published, recorded, lost and the recorder's CPU fraction."""
    from gyropto_ros.io import bags, contract
    from gyropto_ros.io.processes import interrupt, start

    qos = contract.MEASUREMENT_PUBLISH
    if depth:
        from rclpy.qos import QoSProfile

        qos = QoSProfile(depth=depth, reliability=qos.reliability, history=qos.history, durability=qos.durability)
    pubs = {t: node.create_publisher(type(m), contract.absolute(t), qos) for t, m in topics.items()}
    bag = folder / name
    patterns = "[" + ", ".join(topics) + "]"
    proc = start("bag_record", "--ros-args", "-p", f"output:={bag}", "-p", f"topics:={patterns}",
                 log_dir=folder / f"{name}_log")
    try:
        deadline = time.monotonic() + 30
        while not all(p.get_subscription_count() for p in pubs.values()):
            if time.monotonic() > deadline:
                raise RuntimeError(f"bag_record did not subscribe: {folder / (name + '_log')}")
            time.sleep(0.05)
        cpu0, t0 = _procs.cpu_seconds(proc.pid), time.monotonic()
        period, k, published = 1.0 / rate, 0, 0
        while k * period < duration:
            wait = t0 + k * period - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            for t, m in topics.items():
                pubs[t].publish(m)
                published += 1
            k += 1
        time.sleep(1.0)  # the last reliable samples
        cpu = (_procs.cpu_seconds(proc.pid) - cpu0) / (time.monotonic() - t0)
        interrupt(proc, timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    for p in pubs.values():
        node.destroy_publisher(p)
    recorded = bags.bag_info(bag).message_count
    return {"published": published, "recorded": recorded, "lost": published - recorded, "cpu": cpu}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="recording time of each case [s]")
    parser.add_argument("--burst-rate", type=float, default=2000.0, help="joint_states rate of the burst case [Hz]")
    parser.add_argument("--writer-messages", type=int, default=100_000)
    parser.add_argument("--publisher-depth", type=int, default=0,
                        help="KEEP_LAST depth of the publishers (default: the contract's MEASUREMENT_PUBLISH)")
    parser.add_argument("--busy", type=int, default=0, help="busy-loop processes competing for the cores")
    args = parser.parse_args(argv)
    _procs.ros_environment()

    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from gyropto_ros.io import contract

    def joint_state():
        return JointState(name=[*contract.JOINT_NAMES, contract.COUPLING], position=[0.1] * 6, velocity=[1.0] * 6,
                          effort=[0.0] * 6)

    load = {contract.JOINT_STATES: joint_state(), contract.SIM_TRUTH: joint_state(),
            contract.CONTROLLER_ESTIMATE: JointState(name=["spin_axis", "flywheel", "slip", "coupling"],
                                                     velocity=[1.0] * 4, effort=[0.1] * 4),
            contract.GENERATOR_POWER: Float64(data=1.0),
            contract.CC_COMMAND: Float64(data=0.5)}
    hogs = _procs.busy_loops(args.busy)
    rclpy.init()
    node = Node("bench_recorder")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        results["writer_rate"] = writer_rate(args.writer_messages, folder)
        results["record_200hz"] = record(node, folder, "steady", load, 200.0, args.duration, args.publisher_depth)
        results["record_burst"] = record(node, folder, "burst", {contract.JOINT_STATES: joint_state()},
                                         args.burst_rate, min(args.duration, 10.0), args.publisher_depth)
    for h in hogs:
        h.kill()
    node.destroy_node()
    rclpy.shutdown()
    results["busy"], results["publisher_depth"] = args.busy, args.publisher_depth or contract.MEASUREMENT_PUBLISH.depth
    results["machine"] = f"{platform.node()} {os.cpu_count()} cores, Python {platform.python_version()}"
    print(json.dumps(results))
    steady, burst = results["record_200hz"], results["record_burst"]
    print(f"{'bag writer (JointState, MCAP)':<44} {results['writer_rate']:>10.0f} msg/s")
    print(f"{'bag_record, 6 topics × 200 Hz':<44} {steady['lost']:>10d} lost of {steady['published']}, "
          f"CPU {steady['cpu']:.1%} of a core")
    print(f"{f'bag_record, joint_states at {args.burst_rate:g} Hz':<44} {burst['lost']:>10d} lost of "
          f"{burst['published']}, CPU {burst['cpu']:.1%} of a core")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
