#!/usr/bin/env python3
"""A rig double: a separate process that publishes joint_states the way a real encoder driver does, runs the
coupling the commands it receives, and plays a script of faults; controller_node faces it unchanged.

The device: the spin axis turns at −70.8 rad/s (the design sea's synchronous speed, with a 2 % ripple at twice
the wave frequency); the flywheel follows the coupling, ϑ̈ = −(c_c (ϑ̇ − θ̇) + c_g ϑ̇)/Jp, with c_c the last
command received (zero-order hold) times ``--driver-gain``, clamped to the coupling's range. Encoders:
4096 counts/rev + 1e-4 rad noise, wrapped to [−π, π). The driver: ``--rate`` Hz, BEST_EFFORT, ±``--jitter``
s, ``--drop`` of the samples lost, the rig's own joint names in its own order (``RIG_NAMES``), stamps on
``--stamp-clock`` (ROS/system time or a steady clock) at the instant the encoders are read (the jitter is in
the sampling, as on a driver that stamps its reads), the applied c_c as the ``coupling_joint`` entry.

Events (``--events``, JSON list of {"t": s, "kind": ..., "duration": s}): stuck (spin-axis encoder frozen),
glitch (one flywheel sample +0.3 rad), noisy (spin-axis noise 0.05 rad), zero_stamps, repeated_stamps,
back (stamps −5 s from then on), forward (+5 s), clock_step (+0.4 s), silence (nothing published),
nan_velocity, missing_joint (no flywheel entry), extra_joint, stop_reporting (no coupling entry from then
on). The timeline starts once the controller's subscription and publishers are matched.

It writes ``--out`` (JSON): every sample it published or dropped (wall time, stamp, event), every command and
estimate and controller diagnostics status it received (wall time), and the controller's CPU use if
``--controller-pid`` is given. Times are time.monotonic() of this process [s].
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import time
from pathlib import Path

RIG_NAMES = {  # contract joint -> the rig's name (published in another order than the contract's)
    "float_pitch": "gimbal_pitch", "float_yaw": "gimbal_yaw", "ring": "ring_joint",
    "spin_axis": "spin_joint", "flywheel": "flywheel_joint"}
PUBLISH_ORDER = ("flywheel", "float_yaw", "spin_axis", "ring", "float_pitch")
COUPLING_JOINT = "coupling_joint"
CONTRACT_ORDER = ("float_pitch", "float_yaw", "ring", "spin_axis", "flywheel")
SPIN_SPEED = -70.8  # [rad/s]
GEAR = 22.54
OMEGA0 = 2 * math.pi / 2.0  # [rad/s] the design sea's peak frequency (Tp 2 s)
COUNTS = 4096
NOISE = 1e-4  # [rad]
JP, CG = 0.10, 8.0e-4  # flywheel polar inertia [kg m²], generator [N m s]: the controller's own values
CC_MIN, CC_MAX, CC_START = 0.005, 0.2, 0.052


def rig_parameters() -> dict:
    """controller_node parameters that face this rig: its joint names and its coupling entry."""
    return {"joint_names": [RIG_NAMES[j] for j in CONTRACT_ORDER], "cc_applied_joint": COUPLING_JOINT}


class Device:
    """Spin axis (prescribed), flywheel (the coupling's dynamics), encoders."""

    def __init__(self, seed: int, driver_gain: float):
        self.rng = random.Random(seed)
        self.t = 0.0
        self.spin_angle = 0.0
        self.fly_angle = 0.0
        self.fly_speed = SPIN_SPEED + 1.0
        self.command = CC_START
        self.driver_gain = driver_gain
        self.q = 2 * math.pi / COUNTS

    @property
    def applied(self) -> float:
        return min(max(self.driver_gain * self.command, CC_MIN), CC_MAX)

    def spin_speed(self, t: float) -> float:
        return SPIN_SPEED * (1.0 + 0.02 * math.sin(2 * OMEGA0 * t))

    def advance(self, dt: float) -> None:
        steps = max(1, int(math.ceil(dt / 2e-4)))
        h = dt / steps
        for _ in range(steps):
            spin = self.spin_speed(self.t)
            acc = -(self.applied * (self.fly_speed - spin) + CG * self.fly_speed) / JP
            self.spin_angle += spin * h
            self.fly_speed += acc * h
            self.fly_angle += self.fly_speed * h
            self.t += h

    def encoder(self, angle: float, noise: float = NOISE) -> float:
        a = round((angle + self.rng.gauss(0.0, noise)) / self.q) * self.q
        return (a + math.pi) % (2 * math.pi) - math.pi

    def positions(self) -> dict[str, float]:
        t = self.t
        return {"float_pitch": 0.1 * math.sin(OMEGA0 * t), "float_yaw": 0.05 * math.cos(OMEGA0 * t),
                "ring": self.spin_angle / GEAR, "spin_axis": self.spin_angle, "flywheel": self.fly_angle}

    def velocities(self) -> dict[str, float]:
        spin = self.spin_speed(self.t)
        return {"float_pitch": 0.1 * OMEGA0 * math.cos(OMEGA0 * self.t), "float_yaw": -0.05 * OMEGA0 * math.sin(
            OMEGA0 * self.t), "ring": spin / GEAR, "spin_axis": spin, "flywheel": self.fly_speed}


def active(events, kind: str, t: float) -> dict | None:
    for e in events:
        if e["kind"] == kind and e["t"] <= t < e["t"] + e.get("duration", 0.0):
            return e
    return None


def since(events, kind: str, t: float) -> bool:
    return any(e["kind"] == kind and t >= e["t"] for e in events)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rate", type=float, default=500.0)
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--jitter", type=float, default=0.0005)
    p.add_argument("--drop", type=float, default=0.05)
    p.add_argument("--stamp-clock", choices=("ros", "steady"), default="ros")
    p.add_argument("--driver-gain", type=float, default=1.0)
    p.add_argument("--events", default="[]", help="JSON list of events (see the module docstring)")
    p.add_argument("--namespace", default="/gyropto")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--controller-pid", type=int, default=0)
    p.add_argument("--match-timeout", type=float, default=30.0)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    events = json.loads(args.events)

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from gyropto_ros.io import contract
    from gyropto_ros.io.convert import set_stamp, stamp_nanoseconds
    from gyropto_ros.io.wait import SubscriptionPump

    rclpy.init()
    node = Node("rig_driver", namespace=args.namespace)
    driver_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    pub = node.create_publisher(JointState, contract.JOINT_STATES, driver_qos)
    device = Device(args.seed, args.driver_gain)
    commands, estimates, diagnostics = [], [], []

    def on_command(msg):
        commands.append((time.monotonic(), msg.data))
        device.command = msg.data

    def on_estimate(msg):  # its coupling entry (the last) is the command that answered the measurement
        estimates.append((time.monotonic(), stamp_nanoseconds(msg.header.stamp), msg.effort[-1]))

    def on_diagnostics(msg):
        now = time.monotonic()
        for s in msg.status:
            if s.name.rsplit("/", 1)[-1] == "controller_node":
                diagnostics.append((now, s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message,
                                    {kv.key: kv.value for kv in s.values}))

    subs = [node.create_subscription(Float64, contract.CC_COMMAND, on_command, contract.COMMAND),
            node.create_subscription(JointState, contract.CONTROLLER_ESTIMATE, on_estimate, 1000),
            node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diagnostics, 100)]
    pump = SubscriptionPump(node.context, subs)
    estimate_topic = f"{args.namespace}/{contract.CONTROLLER_ESTIMATE}"
    command_topic = f"{args.namespace}/{contract.CC_COMMAND}"
    deadline = time.monotonic() + args.match_timeout
    while not (pub.get_subscription_count() > 0 and node.count_publishers(command_topic) > 0
               and node.count_publishers(estimate_topic) > 0):
        if time.monotonic() > deadline:
            raise SystemExit("rig_double: the controller never matched")
        pump.spin_once(0.05)
    pump.spin_once(0.2)

    samples = []
    rng = random.Random(args.seed + 1)
    period = 1.0 / args.rate
    t0 = time.monotonic()
    clock_offset_ns = time.time_ns() - time.monotonic_ns() if args.stamp_clock == "ros" else 0
    cpu0 = cpu_seconds(args.controller_pid) if args.controller_pid else 0.0
    last_stamp_ns = None
    msg = JointState()
    k = 0
    while k * period < args.duration:
        target = t0 + k * period + rng.uniform(-args.jitter, args.jitter)
        while target - time.monotonic() > 3e-4:
            pump.spin_once(target - time.monotonic() - 3e-4)
        while time.monotonic() < target:
            pass
        # the encoders are read at the scheduled (jittered) instant, as by a hardware-timed acquisition: the
        # device advances to it and the stamp is it; a late loop publishes late, it does not sample late
        wall = time.monotonic()
        stamp_ns = int(round(target * 1e9)) + clock_offset_ns
        t = target - t0
        device.advance(max(t - device.t, 0.0))
        k += 1
        if active(events, "silence", t) or rng.random() < args.drop:
            samples.append((wall, None, "dropped" if not active(events, "silence", t) else "silence"))
            pump.spin_once(0.0)
            continue
        tag = ""
        for kind, offset in (("back", -5.0), ("forward", 5.0), ("clock_step", 0.4)):
            if since(events, kind, t):
                stamp_ns += int(offset * 1e9)
        if active(events, "zero_stamps", t):
            stamp_ns, tag = 0, "zero_stamps"
        elif active(events, "repeated_stamps", t) and last_stamp_ns is not None:
            stamp_ns, tag = last_stamp_ns, "repeated_stamps"
        last_stamp_ns = stamp_ns
        pos, vel = device.positions(), device.velocities()
        measured = {j: device.encoder(a) for j, a in pos.items()}
        stuck = active(events, "stuck", t)
        if stuck is not None:
            stuck.setdefault("angle", measured["spin_axis"])
            measured["spin_axis"], tag = stuck["angle"], "stuck"
        if active(events, "noisy", t):
            measured["spin_axis"], tag = device.encoder(pos["spin_axis"], 0.05), "noisy"
        glitch = next((e for e in events if e["kind"] == "glitch" and not e.get("done") and t >= e["t"]), None)
        if glitch is not None:
            glitch["done"] = True
            measured["flywheel"], tag = measured["flywheel"] + 0.3, "glitch"
        joints = list(PUBLISH_ORDER)
        if active(events, "missing_joint", t):
            joints.remove("flywheel")
            tag = "missing_joint"
        names = [RIG_NAMES[j] for j in joints]
        positions = [measured[j] for j in joints]
        velocities = [math.nan if active(events, "nan_velocity", t) else vel[j] for j in joints]
        efforts = [0.0] * len(joints)
        if active(events, "nan_velocity", t):
            tag = "nan_velocity"
        if active(events, "extra_joint", t):
            names, positions, velocities, efforts = (names + ["cable_reel"], positions + [1.0], velocities + [0.0],
                                                     efforts + [0.0])
            tag = "extra_joint"
        if not since(events, "stop_reporting", t):
            names, positions, velocities, efforts = (names + [COUPLING_JOINT], positions + [math.nan],
                                                     velocities + [math.nan], efforts + [device.applied])
        elif not tag:
            tag = "not_reporting"
        set_stamp(msg.header.stamp, stamp_ns)
        msg.name, msg.position, msg.velocity, msg.effort = names, positions, velocities, efforts
        pub.publish(msg)
        samples.append((wall, stamp_ns, tag))
        pump.spin_once(0.0)
    end = time.monotonic()
    while time.monotonic() < end + 0.3:  # the last answers
        pump.spin_once(0.05)
    cpu = (cpu_seconds(args.controller_pid) - cpu0) / (end - t0) if args.controller_pid else None
    args.out.write_text(json.dumps({
        "rate": args.rate, "t0": t0, "end": end, "samples": samples, "commands": commands, "estimates": estimates,
        "diagnostics": diagnostics, "controller_cpu_fraction": cpu, "events": events,
        "applied_final": device.applied}))
    pump.destroy()
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
