"""Compare variants of the law's gains on the tuning seas: law runs only, in the nominal plant and in mismatch
cases, scored by one rule fixed before the runs.

    python scripts/tune_law.py --variant base --variant "margin2:law_margin_exponent=2,law_margin_reference=23" \
        [--cases nominal "Jp -20 %"] [--duration 120] [--workers 2] [--out log/tune_law.json]

Each ``--variant`` is ``NAME`` or ``NAME:KEY=VALUE,KEY=VALUE`` (controller parameters, as ``gyropto evaluate
--set``). Tuning seas only (``jobs.evaluate.tuning_seas``): the held-out seas never choose a gain. The score
of a variant is the sum over the cases of (mean retention + mean net power / 4 W), the rule docs/control.md §2
states. Prints one JSON line, then a table per variant and case, with the median lock margin ``Jp · RMS tilt /
c_g`` [s] of its runs (the controller's own Jp and c_g: the reference the margin factor needs).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gyropto_ros.jobs import evaluate  # noqa: E402

POWER_SCALE = 4.0  # [W] net power per unit of retention in the score


def parse_variant(text: str) -> tuple[str, tuple]:
    name, _, rest = text.partition(":")
    pairs = []
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"variant {name!r}: {item!r} is not KEY=VALUE")
        pairs.append((key.strip(), evaluate.override_value(value)))
    return name.strip(), tuple(pairs)


def _job(item):
    name, overrides, case, sea, duration = item
    r = evaluate.run_policy(evaluate.Run(sea, case, "law", duration=duration, overrides=overrides))
    return {"variant": name, **{k: r[k] for k in ("sea", "case", "retention", "net_power", "mean_power", "mean_cc",
                                                  "tilt_rms")}}


def score(rows: list[dict]) -> float:
    cases = dict.fromkeys(r["case"] for r in rows)
    return float(sum(np.mean([r["retention"] for r in rows if r["case"] == c])
                     + np.mean([r["net_power"] for r in rows if r["case"] == c]) / POWER_SCALE for c in cases))


def paired_difference(rows: list[dict], base: str, other: str) -> tuple[float, float, int]:
    """(score of ``other`` − score of ``base``, its standard error, the number of seas): the two variants' runs
    are paired by sea. With every case on the same seas the score is the mean over the seas of each sea's
    Σ_cases (retention + net power / POWER_SCALE), so the difference is the mean of the seas' differences d, and
    its standard error is std(d) / √n: the noise a variant's gain must stand out of."""
    def per_sea(name):
        out: dict = {}
        for r in rows:
            if r["variant"] == name:
                out[r["sea"]] = out.get(r["sea"], 0.0) + r["retention"] + r["net_power"] / POWER_SCALE
        return out

    a, b = per_sea(base), per_sea(other)
    if set(a) != set(b):
        raise ValueError(f"variants {base!r} and {other!r} were not run on the same seas")
    d = np.array([b[s] - a[s] for s in sorted(a)])
    return float(np.mean(d)), float(np.std(d, ddof=1) / np.sqrt(d.size)) if d.size > 1 else math.nan, int(d.size)


def run_jobs(job, items: list, workers: int, label: str) -> list:
    """``job`` over ``items`` on ``workers`` processes, in order, with progress on stderr every 12 runs."""
    rows, t0 = [], time.monotonic()
    with ProcessPoolExecutor(workers) as pool:
        for i, r in enumerate(pool.map(job, items, chunksize=1)):
            rows.append(r)
            if (i + 1) % 12 == 0 or i + 1 == len(items):
                print(f"[{label}] {i + 1}/{len(items)} runs, {time.monotonic() - t0:.0f} s", file=sys.stderr,
                      flush=True)
    return rows


def case_means(rows: list[dict], cases) -> dict:
    """Mean retention, net power and c_c of ``rows`` per case."""
    keys = ("retention", "net_power", "mean_cc")
    return {c: {k: float(np.mean([r[k] for r in rows if r["case"] == c])) for k in keys} for c in cases}


def tuning_arguments(doc: str, out: str, argv=None) -> tuple[argparse.ArgumentParser, argparse.Namespace, dict]:
    """The options of a variants-on-the-tuning-seas script (``--variant``, ``--cases``, ``--duration``,
    ``--workers``, ``--out``, default ``out``): (the parser, its arguments, the cases by name); an unknown case
    is the parser's error."""
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--variant", action="append", required=True, help="NAME[:KEY=VALUE,...] (repeat)")
    p.add_argument("--cases", nargs="+", default=["nominal", "Jp -20 %"])
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path(out))
    args = p.parse_args(argv)
    names = {c.name: c for c in evaluate.CASES}
    bad = [c for c in args.cases if c not in names]
    if bad:
        p.error(f"unknown case(s) {bad}; known: {', '.join(names)}")
    return p, args, names


def main(argv=None) -> int:
    p, args, names = tuning_arguments(__doc__, "log/tune_law.json", argv)
    try:
        variants = [parse_variant(v) for v in args.variant]
    except ValueError as e:
        p.error(str(e))
    from gyropto_ros.control import load_controller_config

    config = load_controller_config()
    for _, overrides in variants:
        try:
            config.replace(**dict(overrides))
        except Exception as e:  # a bad key or value: refuse before any run
            p.error(f"variant {overrides}: {e}")
    items = [(n, o, names[c], s, args.duration) for n, o in variants for c in args.cases
             for s in evaluate.tuning_seas()]
    t0 = time.monotonic()
    rows = run_jobs(_job, items, args.workers, "tune_law")
    lever = config.inertia_flywheel_polar / config.generator_cg
    summary = []
    for name, overrides in variants:
        mine = [r for r in rows if r["variant"] == name]
        per_case = case_means(mine, args.cases)
        margin = float(np.median([lever * r["tilt_rms"] for r in mine if r["case"] == args.cases[0]]))
        summary.append({"variant": name, "overrides": [list(o) for o in overrides], "cases": per_case,
                        "score": score(mine), "median_margin_s": margin})
    for s in summary[1:]:  # against the first variant, paired by sea
        delta, se, n = paired_difference(rows, summary[0]["variant"], s["variant"])
        s["difference"] = {"against": summary[0]["variant"], "delta": delta, "standard_error": se, "seas": n}
    result = {"script": "tune_law", "duration": args.duration, "seas": "tuning", "cases": args.cases,
              "seconds": time.monotonic() - t0, "variants": summary, "runs": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}))
    print("\n| variant | " + " | ".join(f"{c}: retention / net W / mean c_c" for c in args.cases)
          + " | score | median margin [s] |")
    print("|---" * (len(args.cases) + 3) + "|")
    for s in summary:
        cells = [f"{v['retention']:.3f} / {v['net_power']:.2f} / {v['mean_cc']:.4f}" for v in s["cases"].values()]
        print(f"| {s['variant']} | " + " | ".join(cells) + f" | {s['score']:.3f} | {s['median_margin_s']:.1f} |")
    for s in summary[1:]:
        d = s["difference"]
        print(f"{s['variant']} − {d['against']}: {d['delta']:+.3f} ± {d['standard_error']:.3f} (standard error, "
              f"paired over {d['seas']} seas)")
    best = max(summary, key=lambda s: s["score"])
    print(f"\nhighest score: {best['variant']} ({best['score']:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
