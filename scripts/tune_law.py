"""Compare variants of the law's gains on the tuning seas: law runs only, in the nominal plant and in mismatch
cases, scored by one rule fixed before the runs.

    python scripts/tune_law.py --variant base --variant "margin2:law_margin_exponent=2,law_margin_reference=23" \
        [--cases nominal "Jp -20 %"] [--duration 120] [--workers 2] [--out log/tune_law.json] \
        [--seeds 1 2] [--merge log/earlier_tune_law.json]

Each ``--variant`` is ``NAME`` or ``NAME:KEY=VALUE,KEY=VALUE`` (controller parameters, as ``gyropto evaluate
--set``). Tuning seas only (``jobs.evaluate.tuning_seas``): the held-out seas never choose a gain. The score
of a variant is the sum over the cases of (mean retention + mean net power / 4 W), the rule docs/control.md §2
states. Prints one JSON line, then a table per variant and case, with the median lock margin ``Jp · RMS tilt /
c_g`` [s] of its runs (the controller's own Jp and c_g: the reference the margin factor needs), and each
variant's paired difference from the first, over the score and per case (with the seas it changed: where it acts).

``--seeds`` runs the tuning grid with other seeds (a larger tuning set: no held-out seed is accepted), and
``--merge`` (repeatable) adds the runs of earlier ``tune_law`` JSONs of the same variants, cases and duration on
other seeds, so that the scores and the paired differences are taken over all the seas.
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


def checked_variant(p: argparse.ArgumentParser, text: str, config=None) -> tuple[str, tuple]:
    """``parse_variant(text)``, its overrides accepted by the controller's configuration (``config``, default the
    file's): else the parser's error, before any run."""
    try:
        name, overrides = parse_variant(text)
        if config is None:
            from gyropto_ros.control import load_controller_config

            config = load_controller_config()
        config.replace(**dict(overrides))
    except Exception as e:  # a malformed item, a bad key or value
        p.error(f"{text}: {e}")
    return name, overrides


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


def paired_by_case(rows: list[dict], base: str, other: str, cases) -> dict:
    """Per case, ``paired_difference`` of its runs and the number of seas whose run differs at all (retention or
    net power): where a variant acts. Over cases run on the same seas the deltas add up to the score's."""
    out = {}
    for c in cases:
        mine = [r for r in rows if r["case"] == c]
        delta, se, n = paired_difference(mine, base, other)
        runs = {(r["variant"], r["sea"]): (r["retention"], r["net_power"]) for r in mine}
        changed = sum(runs[base, s] != runs[other, s] for v, s in runs if v == base)
        out[c] = {"delta": delta, "standard_error": se, "seas": n, "changed": changed}
    return out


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


def tuning_arguments(doc: str, out: str, argv=None, seeds: bool = False
                     ) -> tuple[argparse.ArgumentParser, argparse.Namespace, dict]:
    """The options of a variants-on-the-tuning-seas script (``--variant``, ``--cases``, ``--duration``,
    ``--workers``, ``--out``, default ``out``; with ``seeds``, ``--seeds`` and ``--merge`` too): (the parser, its
    arguments, the cases by name); an unknown case is the parser's error."""
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--variant", action="append", required=True, help="NAME[:KEY=VALUE,...] (repeat)")
    p.add_argument("--cases", nargs="+", default=["nominal", "Jp -20 %"])
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path(out))
    if seeds:
        p.add_argument("--seeds", type=int, nargs="+", default=list(evaluate.TUNING_SEEDS),
                       help="the tuning grid's seeds (default: the protocol's)")
        p.add_argument("--merge", type=Path, action="append", default=[],
                       help="an earlier tune_law JSON with runs of these variants on other seeds (repeat)")
    args = p.parse_args(argv)
    names = known_cases(p, args.cases)
    return p, args, names


def known_cases(p: argparse.ArgumentParser, wanted) -> dict:
    """The protocol's cases by name; a name of ``wanted`` that is none of them is ``p``'s error."""
    names = {c.name: c for c in evaluate.CASES}
    bad = [c for c in wanted if c not in names]
    if bad:
        p.error(f"unknown case(s) {bad}; known: {', '.join(names)}")
    return names


def merged_runs(paths, variants: list, cases, duration: float, seas) -> list[dict]:
    """The runs of ``variants`` ((name, overrides) pairs) and ``cases`` in the ``tune_law`` JSONs ``paths``: each
    file of the same duration, with the cases, and with each of those variants it has under the same overrides;
    together every variant and case on the same seas, none twice, and none of ``seas`` among them."""
    wanted = dict(variants)
    runs = []
    for path in paths:
        earlier = json.loads(Path(path).read_text())
        if earlier.get("script") != "tune_law" or earlier["duration"] != duration:
            raise ValueError(f"{path}: not a tune_law run of {duration:g} s")
        missing = [c for c in cases if c not in earlier["cases"]]
        if missing:
            raise ValueError(f"{path}: case(s) {missing} not there")
        for v in earlier["variants"]:
            if v["variant"] in wanted and [tuple(o) for o in v["overrides"]] != list(wanted[v["variant"]]):
                raise ValueError(f"{path}: variant {v['variant']!r} has the overrides {v['overrides']}")
        runs += [r for r in earlier["runs"] if r["variant"] in wanted and r["case"] in cases]
    their: dict = {(n, c): [] for n in wanted for c in cases}
    for r in runs:
        their[r["variant"], r["case"]].append(r["sea"])
    sets = {frozenset(v) for v in their.values()}
    if len(sets) != 1 or any(len(v) != len(set(v)) for v in their.values()) or not runs:
        raise ValueError("the variants and cases are not each there once on the same seas")
    shared = set(next(iter(sets))) & {s.label for s in seas}
    if shared:
        raise ValueError(f"seas of this run are there already: {sorted(shared)}")
    return runs


def main(argv=None) -> int:
    p, args, names = tuning_arguments(__doc__, "log/tune_law.json", argv, seeds=True)
    from gyropto_ros.control import load_controller_config

    config = load_controller_config()
    variants = [checked_variant(p, v, config) for v in args.variant]
    seas = evaluate.tuning_seas(tuple(dict.fromkeys(args.seeds)))
    clash = evaluate.check_disjoint(seas, evaluate.held_out_seas())
    if clash:
        p.error(f"--seeds {args.seeds}: not disjoint from the held-out seas ({'; '.join(clash)})")
    try:
        earlier = merged_runs(args.merge, variants, args.cases, args.duration, seas) if args.merge else []
    except (OSError, ValueError, KeyError) as e:
        p.error(f"--merge {args.merge}: {e}")
    items = [(n, o, names[c], s, args.duration) for n, o in variants for c in args.cases for s in seas]
    t0 = time.monotonic()
    rows = earlier + run_jobs(_job, items, args.workers, "tune_law")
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
        s["difference"] = {"against": summary[0]["variant"], "delta": delta, "standard_error": se, "seas": n,
                           "cases": paired_by_case(rows, summary[0]["variant"], s["variant"], args.cases)}
    result = {"script": "tune_law", "duration": args.duration, "seas": "tuning", "seeds": args.seeds,
              "merged": [str(m) for m in args.merge], "cases": args.cases,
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
        for c, e in d["cases"].items():
            print(f"  {c}: {e['delta']:+.4f} ± {e['standard_error']:.4f} ({e['changed']} of {e['seas']} seas changed)")
    best = max(summary, key=lambda s: s["score"])
    print(f"\nhighest score: {best['variant']} ({best['score']:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
