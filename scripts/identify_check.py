"""How well the controller's online identification finds the plant's Jp and c_g: the law's batch runs on a few
held-out seas in the nominal and mismatched plants, their encoder angles (the sensor model: quantised, with
noise) fed to ``control.identify.PlantIdentifier`` with no forgetting, and once more with the float's angles
read as 0 (the float's term left out).

    python scripts/identify_check.py [--duration 120] [--window 2]

Prints a table of identified / true Jp, c_g and Jp/c_g per run, and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gyropto_ros.control.identify import PlantIdentifier  # noqa: E402
from gyropto_ros.jobs import evaluate  # noqa: E402
from gyropto_ros.model.sensors import SensorConfig, SensorModel  # noqa: E402

SEAS = (evaluate.Sea(0.3, 2.5, 305), evaluate.Sea(0.5, 2.05, 313), evaluate.Sea(0.7, 1.6, 321))
CASES = ("nominal", "c_g +20 %", "Jp -20 %")


def check(sea, case, duration: float, window: float) -> list[dict]:
    result, _, _ = evaluate.simulate_run(evaluate.Run(sea, case, "law", duration=duration))
    sim = evaluate.assemble(case.plant)[1].sensor
    sensors = SensorModel(SensorConfig(sim.encoder_counts, sim.position_noise, sim.velocity_noise, sea.seed))
    angles = np.array([sensors.measure(p, v)[0] for p, v in zip(result.positions, result.velocities, strict=True)])
    device = result.model.device
    rows = []
    for blind in (False, True):
        ident = PlantIdentifier(window, 1e12)
        for k in range(1, len(result.t)):
            seen = angles[k].copy()
            if blind:
                seen[0] = seen[1] = 0.0
            ident.observe(float(result.t[k]), seen, float(result.coupling_cc[k - 1]))
        jp, cg = ident.estimate()
        rows.append({"sea": sea.label, "case": case.name, "float_term": not blind,
                     "jp": jp / device.inertia_flywheel_polar, "cg": cg / device.generator_cg,
                     "lever": (jp / cg) / (device.inertia_flywheel_polar / device.generator_cg)})
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--window", type=float, default=2.0)
    args = p.parse_args(argv)
    names = {c.name: c for c in evaluate.CASES}
    rows = [r for sea in SEAS for name in CASES for r in check(sea, names[name], args.duration, args.window)]
    print("| sea | plant | float term | Jp found / true | c_g found / true | Jp/c_g found / true |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['sea']} | {r['case']} | {'yes' if r['float_term'] else 'no'} | {r['jp']:.3f} | {r['cg']:.3f} | "
              f"{r['lever']:.3f} |")
    print(json.dumps({"script": "identify_check", "duration": args.duration, "window": args.window, "runs": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
