"""Batch and ROS agree: the law on held-out seas, once in the batch twin (``gyropto evaluate``'s ``run_policy``)
and once closed loop through the ROS nodes (wave_node → sim_node → controller_node, lockstep, recorded), with
the same sea, the same start and the same sensor model; the protocol's metrics of both, side by side. The wave
stream leads the clock by ``evaluate.WAVE_PREVIEW`` (the preview the batch gives the law's predictive mode) and
the controller is given the sea's peak frequency, as in the batch.

    python scripts/ros_vs_batch.py [--seas 2 12 22] [--duration 120] [--out log/ros_vs_batch]

Run it from the built workspace (``./run.sh shell``). ``--seas`` are indices into the held-out grid (row-major,
Hs 0.3–0.7 m × Tp 1.6–2.5 s; the default picks a weak, a middle and a strong sea of different periods).

What is the same: the sea (the batch's random-phase JONSWAP, ramp included, written as a measured record at
50 Hz and streamed by wave_node), the device file, the start (ψ̇(0) from the calibration at the sea's peak
frequency), the sensor model and its seed, the Controller and its configuration. What differs: the ROS sim
turns η into the excitation moments with its causal-window convolution (``sim.elevation``) where the batch
uses the spectral excitation, and the noise draws of the sensors are taken in a different order. The runs are
chaotic (docs/control.md §2), so agreement is judged on the protocol's figures, with the tolerances
``RETENTION_TOLERANCE`` and ``POWER_TOLERANCE``. Prints one JSON line and a table; exit code 1 if a sea is
outside them.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 230)))

RETENTION_TOLERANCE = 0.10  # absolute, on the sync retention over t ≥ SKIP
POWER_TOLERANCE = 0.10  # relative, on the mean generator power over t ≥ SKIP
DEFAULT_SEAS = (2, 12, 22)  # Hs 0.3 Tp 2.05, Hs 0.5 Tp 2.05, Hs 0.7 Tp 2.05 … see --seas
RECORD_MARGIN = 30.0  # [s] of record beyond the run (more than the preview horizon below)


def write_record(spectrum, duration: float, path: Path, rate: float = 50.0) -> Path:
    t = np.arange(0.0, duration + RECORD_MARGIN, 1.0 / rate)
    np.savetxt(path, np.column_stack([t, spectrum.elevation(t)]), delimiter=",", header="t,eta",
               comments="", fmt="%.9f")
    return path


def ros_metrics(bag: Path, model, omega0: float) -> dict:
    """The protocol's figures (``evaluate.spin_metrics``) from a run's bag: sim/truth (true joint velocities),
    generator/power, the applied c_c (the coupling entry of joint_states, at the truth's stamps)."""
    from gyropto_ros.io import bags, contract
    from gyropto_ros.io.convert import stamp_seconds
    from gyropto_ros.jobs.evaluate import spin_metrics
    from gyropto_ros.model.dynamics import stored_energy

    topics = {k: contract.absolute(v) for k, v in (("truth", contract.SIM_TRUTH),
                                                   ("power", contract.GENERATOR_POWER),
                                                   ("joints", contract.JOINT_STATES))}
    data = bags.read_topics(bag, list(topics.values()))

    def stamps(messages):
        return np.array([stamp_seconds(m.header.stamp) for _, m in messages])

    truth, joints = data[topics["truth"]], data[topics["joints"]]
    t = stamps(truth)
    v = np.array([list(m.velocity[:5]) for _, m in truth])
    power = np.array([m.data for _, m in data[topics["power"]]])
    n = min(len(t), len(power))
    t, v, power = t[:n], v[:n], power[:n]
    coupling = len(contract.JOINT_NAMES)
    cc = np.interp(t, stamps(joints), [m.effort[coupling] for _, m in joints])
    out = spin_metrics(t, v[:, 2], power, stored_energy(model.device, v[:, 2], v[:, 4]), cc, omega0)
    out.update(samples=int(n), end=float(t[-1]))
    return out


def run_ros(sea, duration: float, out: Path, plant, omega0: float) -> tuple[dict, float]:
    from gyropto_ros.io.closed_loop import ClosedLoop
    from gyropto_ros.jobs.evaluate import RAMP, WAVE_PREVIEW
    from gyropto_ros.waves import jonswap

    out.mkdir(parents=True, exist_ok=True)
    spectrum = jonswap(sea.hs, sea.tp, sea.gamma, sea.seed, ramp_duration=RAMP)
    record = write_record(spectrum, duration, out / "sea.csv")
    cal = plant.device.calibration
    # the wave stream leads the clock as far as the batch gives the predictive mode its preview, and starts once the
    # recorder, the controller and the sim have subscribed (the controller needs the stream from its first sample);
    # the controller has the batch's device model and is told the sea's ω0, as the batch tells it (evaluate._law)
    overrides = {"wave_node": {"record_csv": str(record), "preview_horizon": WAVE_PREVIEW, "wait_for_subscribers": 3},
                 "sim_node": {"initial_ring": cal.initial_ring, "initial_ring_speed": cal.initial_ring_speed * omega0,
                              "sensor_seed": sea.seed},
                 "controller_node": {"plan_device_file": "gyropto.yaml", "law_plan_peak_frequency": omega0}}
    wall0 = time.monotonic()
    with ClosedLoop(out, "jonswap_default", duration=duration, overrides=overrides) as loop:
        loop.start()
        code = loop.wait_sim_exit(wall_timeout=20 * duration + 120.0)
        stops = loop.stop()
    wall = time.monotonic() - wall0
    if code != 0 or any(c != 0 for c, _ in stops.values()):
        raise RuntimeError(f"{sea.label}: sim exit {code}, stops {stops}; logs in {out / 'logs'}")
    return ros_metrics(loop.bag, plant.model, omega0), wall


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seas", type=int, nargs="+", default=list(DEFAULT_SEAS), help="held-out grid indices")
    p.add_argument("--duration", type=float, default=120.0, help="s of sim time per run")
    p.add_argument("--out", type=Path, default=Path("log/ros_vs_batch"))
    args = p.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from gyropto_ros.jobs.evaluate import CASES, Run, assemble, held_out_seas, run_policy
    from gyropto_ros.waves import jonswap

    seas = held_out_seas()
    bad = [i for i in args.seas if not 0 <= i < len(seas)]
    if bad:
        p.error(f"--seas {bad}: indices of the held-out grid are 0–{len(seas) - 1}")
    plant, _ = assemble(())
    stamp = time.strftime("%Y%m%d_%H%M%S", time.gmtime())
    rows = []
    for k, i in enumerate(args.seas):
        sea = seas[i]
        omega0 = float(jonswap(sea.hs, sea.tp, sea.gamma, sea.seed).peak_frequency)
        print(f"[ros_vs_batch] {k + 1}/{len(args.seas)} {sea.label}: batch …", file=sys.stderr, flush=True)
        t0 = time.monotonic()
        batch = run_policy(Run(sea, CASES[0], "law", duration=args.duration))
        batch_wall = time.monotonic() - t0
        print(f"[ros_vs_batch] {k + 1}/{len(args.seas)} {sea.label}: ROS closed loop …", file=sys.stderr, flush=True)
        ros, ros_wall = run_ros(sea, args.duration, args.out / f"{stamp}_{i:02d}", plant, omega0)
        d_ret = ros["retention"] - batch["retention"]
        d_pow = (ros["mean_power"] - batch["mean_power"]) / batch["mean_power"]
        rows.append({"sea": sea.label, "index": i, "batch": {key: batch[key] for key in
                                                              ("retention", "mean_power", "net_power", "mean_cc")},
                     "ros": ros, "retention_difference": d_ret, "power_difference_relative": d_pow,
                     "within": abs(d_ret) <= RETENTION_TOLERANCE and abs(d_pow) <= POWER_TOLERANCE,
                     "batch_wall_s": batch_wall, "ros_wall_s": ros_wall})
    result = {"script": "ros_vs_batch", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "duration": args.duration, "retention_tolerance": RETENTION_TOLERANCE,
              "power_tolerance": POWER_TOLERANCE, "seas": rows}
    print(json.dumps(result))
    print("\n| sea | batch: retention / mean W / net W / mean c_c | ROS: retention / mean W / net W / mean c_c "
          "| Δ retention | Δ power | within |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        b, s = r["batch"], r["ros"]
        print(f"| {r['sea']} | {b['retention']:.3f} / {b['mean_power']:.2f} / {b['net_power']:.2f} / "
              f"{b['mean_cc']:.4f} | {s['retention']:.3f} / {s['mean_power']:.2f} / {s['net_power']:.2f} / "
              f"{s['mean_cc']:.4f} | {r['retention_difference']:+.3f} | {100 * r['power_difference_relative']:+.1f} % "
              f"| {'yes' if r['within'] else '**no**'} |")
    return 0 if all(r["within"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
