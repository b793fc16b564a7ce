"""``gyropto demo``: the main job. A closed-loop sea-state run of the three nodes in lockstep sim time.

wave_node, sim_node and controller_node start as separate processes resolved through the ament index
(as ``ros2 run`` would start them) with the parameters of ``config/``; ``bag_record`` records every
contract topic to a rosbag2 bag; the sim's ``/clock`` drives a progress line; when the sim reaches the
duration it exits, the others are stopped with SIGINT, and the summary and plots are computed from the
bag (the same code as ``gyropto analyze``).
"""

from __future__ import annotations

import os
import random
import sys
import time
from datetime import datetime, timezone
from pathlib import Path


def add_arguments(p):
    p.add_argument("--preset", default="jonswap_design",
                   help="sea state of config/sea_states.yaml (default: the design JONSWAP sea)")
    p.add_argument("--seed", type=int, default=-1, help="random-phase seed of an irregular sea (-1: the preset's)")
    p.add_argument("--duration", type=float, default=300.0, help="sim time to run [s]")
    p.add_argument("--dof", type=int, choices=(3, 4), default=4, help="3-DOF (rigid) or 4-DOF (coupling)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default out/demo-<UTC time>)")
    p.add_argument("--timeout", type=float, default=None,
                   help="wall-clock limit [s] (default: 120 s + 2 × the duration)")
    p.add_argument("--isolate", action="store_true",
                   help="a random ROS_DOMAIN_ID, localhost only (as the tests do)")


class _Progress:
    def __init__(self, duration: float):
        self.duration = duration
        self.wall0 = time.monotonic()
        self.next = 0.0
        self.tty = sys.stdout.isatty()

    def __call__(self, sim_time: float) -> None:
        now = time.monotonic()
        if now < self.next:
            return
        self.next = now + (1.0 if self.tty else 10.0)
        done = min(1.0, sim_time / self.duration) if self.duration > 0 else 0.0
        bar = "#" * int(done * 30) + "-" * (30 - int(done * 30))
        rtf = sim_time / max(now - self.wall0, 1e-9)
        line = f"[{bar}] sim {sim_time:7.1f}/{self.duration:g} s  {rtf:5.1f}× real time"
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", flush=True)


def run(args) -> int:
    from gyropto_ros.io.closed_loop import ClosedLoop, ClosedLoopError
    from gyropto_ros.jobs import report
    from gyropto_ros.jobs.analyze import record_from_bag

    out = args.out or Path("out") / datetime.now(timezone.utc).strftime("demo-%Y%m%d-%H%M%S")
    if args.isolate:
        os.environ["ROS_DOMAIN_ID"] = str(random.randint(1, 230))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    limit = args.timeout if args.timeout is not None else 120.0 + 2.0 * args.duration
    print(f"gyropto demo: {args.preset} (seed {args.seed}), {args.dof}-DOF, {args.duration:g} s of sim time, "
          f"lockstep → {out}", flush=True)
    try:
        with ClosedLoop(out, args.preset, args.seed, args.duration, args.dof) as loop:
            loop.start()
            wall0 = time.monotonic()
            progress = _Progress(args.duration)
            code = loop.wait_sim_exit(limit, progress)
            wall = time.monotonic() - wall0
            progress.next = 0.0
            progress(loop.sim_time)
            if progress.tty:
                print()
            loop.stop()
            if code != 0:
                raise ClosedLoopError(f"sim_node exited with code {code}: see {loop.log('sim_node')}")
    except (ClosedLoopError, KeyboardInterrupt) as exc:
        print(f"\ngyropto demo: {exc or 'interrupted'}", file=sys.stderr)
        return 1
    record = record_from_bag(out / "bag")
    summary = report.summarize(record, wall_time=wall)
    print(report.format_summary(summary))
    plots = report.write_plots(record, out)
    print(f"bag: {out / 'bag'}\nplots: " + ", ".join(str(p) for p in plots) + f"\noutput folder: {out}")
    return 0
