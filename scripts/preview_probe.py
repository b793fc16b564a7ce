"""Would a wave preview, or extremum seeking on power, help the law? A probe on the tuning seas, before any node
or parameter is written.

    python scripts/preview_probe.py --variant base --variant "k1_h8:k=1,horizon=8" [--cases nominal "Jp -20 %"]
    python scripts/preview_probe.py --variant base --variant "es:es_amp=0.3,es_period=10,es_gain=1,deadband=0.0005"

A rig with a wave probe up-wave sees the elevation η some seconds before it reaches the float (the
``wave/elevation`` stream leads the clock by its preview horizon). This probe gives the law that preview in the
batch twin and multiplies its target by

    preview factor = clamp((RMS η over [t, t + horizon] / RMS η over [t − past, t]) ** k, 1/4, 4)

(1 while less than ``past`` s of the sea has gone by): k > 0 stiffens the coupling ahead of a wave group that is
stronger than the recent sea and softens it ahead of a lull, earlier than the float's motion could tell. The
variants, seas, plants and score are those of ``scripts/tune_law.py`` (tuning seas only, law runs only): a
variant worth a node parameter must beat the law's score there by more than the runs' noise (≈ 0.05).
The second probe, extremum seeking (``PowerSeeker``), dithers the target and climbs the power's slope in ln c_c;
its dither needs a play narrower than the law's (``deadband``, the law's ``law_deadband`` for that variant).
``unknown`` is the margin factor while the margin is not yet known (the first ``law_tilt_time`` of float data;
the law uses 1): a small value starts the law from the coupling's floor.
Each ``--variant`` is ``NAME`` or ``NAME:KNOB=VALUE,…`` with the knobs of ``KNOBS`` (defaults: k 0, horizon 8 s,
past 20 s; es_amp 0, es_period 10 s, es_gain 0; the configured deadband).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from gyropto_ros.jobs import evaluate  # noqa: E402
from tune_law import case_means, parse_variant, run_jobs, score, tuning_arguments  # noqa: E402

GRID = 0.05  # [s] the elevation grid the windows are summed on
FACTOR_RANGE = (0.25, 4.0)
KNOBS = ("k", "horizon", "past", "es_amp", "es_period", "es_gain", "deadband", "unknown")


def preview_factor(sea, duration: float, k: float, horizon: float, past: float):
    """A function t → the preview factor for ``sea`` (the module docstring), from η on a GRID-s grid."""
    from gyropto_ros.waves import jonswap

    spectrum = jonswap(sea.hs, sea.tp, sea.gamma, sea.seed, ramp_duration=evaluate.RAMP)
    t = np.arange(0.0, duration + horizon + 2 * GRID, GRID)
    energy = np.concatenate(([0.0], np.cumsum(spectrum.elevation(t) ** 2) * GRID))  # ∫η² from 0 to t[i]

    def at(x: float) -> float:
        return float(energy[min(max(int(round(x / GRID)), 0), len(energy) - 1)])

    def factor(now: float) -> float:
        if k == 0.0 or now < past:
            return 1.0
        ahead = (at(now + horizon) - at(now)) / horizon
        recent = (at(now) - at(now - past)) / past
        if not recent > 0.0:
            return 1.0
        return min(max((ahead / recent) ** (0.5 * k), FACTOR_RANGE[0]), FACTOR_RANGE[1])

    return factor


class PowerSeeker:
    """Extremum seeking on the generator power, as the MPPT of gyroscopic WECs: the target × ``exp(a sin(2π t /
    period)) · g``; the controller's own power estimate c_g ϑ̇² (its ϑ̇ estimate), high-passed by its
    ``period``-long mean, times the dither gives the slope of the power in ln c_c, and ``d ln g/dt = gain ·
    slope / mean power`` climbs it (g within FACTOR_RANGE)."""

    def __init__(self, amplitude: float, period: float, gain: float, cg: float):
        self.amplitude, self.period, self.gain, self.cg = amplitude, period, gain, cg
        self.log_g, self.mean, self.stamp = 0.0, float("nan"), None

    def factor(self, now: float, flywheel_speed: float) -> float:
        if self.gain == 0.0 and self.amplitude == 0.0:
            return 1.0
        power = self.cg * flywheel_speed ** 2
        dt = 0.0 if self.stamp is None else max(now - self.stamp, 0.0)
        self.stamp = now
        if math.isnan(self.mean):
            self.mean = power
        self.mean += min(dt / self.period, 1.0) * (power - self.mean)
        phase = 2.0 * math.pi * now / self.period
        if self.mean > 0.0:
            self.log_g += self.gain * dt * (power - self.mean) * math.sin(phase) / self.mean
        self.log_g = min(max(self.log_g, math.log(FACTOR_RANGE[0])), math.log(FACTOR_RANGE[1]))
        return math.exp(self.log_g + self.amplitude * math.sin(phase))


def _job(item):
    name, knobs, case, sea, duration = item
    from gyropto_ros.control import load_controller_config
    from gyropto_ros.control.law import CouplingLaw

    factor = preview_factor(sea, duration, knobs.get("k", 0.0), knobs.get("horizon", 8.0), knobs.get("past", 20.0))
    seeker = PowerSeeker(knobs.get("es_amp", 0.0), knobs.get("es_period", 10.0), knobs.get("es_gain", 0.0),
                         load_controller_config().generator_cg)
    plain_target, plain_margin = CouplingLaw.target, CouplingLaw.margin_factor
    extra = {"factor": 1.0}

    def target(self, stamp, estimate):
        extra["factor"] = factor(stamp) * seeker.factor(stamp, estimate.flywheel_speed)
        return plain_target(self, stamp, estimate)

    CouplingLaw.target = target
    unknown = knobs.get("unknown", 1.0)  # the margin factor while the margin is not yet known (the law: 1)

    def margin_factor(self, lever=None):
        known = math.isfinite(self.margin(lever))
        return (plain_margin(self, lever) if known else unknown) * extra["factor"]

    CouplingLaw.margin_factor = margin_factor
    try:
        overrides = (("law_deadband", knobs["deadband"]),) if "deadband" in knobs else ()
        r = evaluate.run_policy(evaluate.Run(sea, case, "law", duration=duration, overrides=overrides))
    finally:
        CouplingLaw.target, CouplingLaw.margin_factor = plain_target, plain_margin
    return {"variant": name, **{k: r[k] for k in ("sea", "case", "retention", "net_power", "mean_power", "mean_cc")}}


def main(argv=None) -> int:
    p, args, names = tuning_arguments(__doc__, "log/preview_probe.json", argv)
    variants = []
    for text in args.variant:
        name, pairs = parse_variant(text)
        knobs = dict(pairs)
        if set(knobs) - set(KNOBS) or not all(math.isfinite(v) for v in knobs.values()):
            p.error(f"variant {text!r}: knobs are {', '.join(KNOBS)} (finite numbers)")
        variants.append((name, knobs))
    items = [(n, kn, names[c], s, args.duration) for n, kn in variants for c in args.cases
             for s in evaluate.tuning_seas()]
    t0 = time.monotonic()
    rows = run_jobs(_job, items, args.workers, "preview_probe")
    summary = []
    for name, knobs in variants:
        mine = [r for r in rows if r["variant"] == name]
        per_case = case_means(mine, args.cases)
        summary.append({"variant": name, "knobs": knobs, "cases": per_case, "score": score(mine)})
    result = {"script": "preview_probe", "duration": args.duration, "seas": "tuning", "cases": args.cases,
              "seconds": time.monotonic() - t0, "variants": summary, "runs": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}))
    print("\n| variant | " + " | ".join(f"{c}: retention / net W / mean c_c" for c in args.cases) + " | score |")
    print("|---" * (len(args.cases) + 2) + "|")
    for s in summary:
        cells = [f"{v['retention']:.3f} / {v['net_power']:.2f} / {v['mean_cc']:.4f}" for v in s["cases"].values()]
        print(f"| {s['variant']} | " + " | ".join(cells) + f" | {s['score']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
