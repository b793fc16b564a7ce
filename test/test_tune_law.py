"""scripts/tune_law.py: the score and the paired difference a variant's gain is judged by."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))

import tune_law  # noqa: E402

from gyropto_ros.jobs.evaluate import Sea  # noqa: E402


def rows(variant, values):
    """Runs of ``variant``: {(case, sea): (retention, net power)}."""
    return [{"variant": variant, "case": c, "sea": s, "retention": r, "net_power": p}
            for (c, s), (r, p) in values.items()]


def test_the_paired_difference_is_the_score_difference_with_the_seas_standard_error():
    seas, cases = ("a", "b", "c", "d"), ("nominal", "Jp -20 %")
    rng = np.random.default_rng(3)
    base = {(c, s): (rng.uniform(0.7, 1.0), rng.uniform(3, 6)) for c in cases for s in seas}
    other = {k: (r + rng.normal(0, 0.02), p + rng.normal(0.1, 0.2)) for k, (r, p) in base.items()}
    runs = rows("base", base) + rows("other", other)
    delta, se, n = tune_law.paired_difference(runs, "base", "other")
    assert n == 4
    assert delta == pytest.approx(tune_law.score(rows("other", other)) - tune_law.score(rows("base", base)), abs=1e-12)
    d = [sum(other[c, s][0] - base[c, s][0] + (other[c, s][1] - base[c, s][1]) / tune_law.POWER_SCALE for c in cases)
         for s in seas]
    assert se == pytest.approx(np.std(d, ddof=1) / 2.0, rel=1e-12) and se > 0
    # the same runs twice: no difference and no noise
    assert tune_law.paired_difference(runs, "base", "base") == (0.0, 0.0, 4)


def test_variants_on_different_seas_cannot_be_paired():
    runs = rows("base", {("nominal", "a"): (0.9, 5.0), ("nominal", "b"): (0.9, 5.0)})
    runs += rows("other", {("nominal", "a"): (0.9, 5.0)})
    with pytest.raises(ValueError, match="not run on the same seas"):
        tune_law.paired_difference(runs, "base", "other")
    one = rows("base", {("nominal", "a"): (0.9, 5.0)}) + rows("other", {("nominal", "a"): (0.8, 5.0)})
    delta, se, n = tune_law.paired_difference(one, "base", "other")
    assert delta == pytest.approx(-0.1) and math.isnan(se) and n == 1


def earlier_run(tmp_path, name="earlier.json", duration=120.0, overrides=(("k", 1.0),), seas=("a", "b")):
    """A tune_law JSON of variants "base" and "x" (``overrides``) in case "nominal" on ``seas``."""
    runs = (rows("base", {("nominal", s): (0.9, 5.0) for s in seas})
            + rows("x", {("nominal", s): (0.8, 6.0) for s in seas}))
    path = tmp_path / name
    path.write_text(json.dumps({"script": "tune_law", "duration": duration, "cases": ["nominal"], "runs": runs,
                                "variants": [{"variant": "base", "overrides": []},
                                             {"variant": "x", "overrides": [list(o) for o in overrides]}]}))
    return path


VARIANTS = [("base", ()), ("x", (("k", 1.0),))]


def test_an_earlier_runs_seas_join_this_ones(tmp_path):
    seas = [Sea(0.35, 1.7, 3)]  # this run's: not in the earlier file
    runs = tune_law.merged_runs([earlier_run(tmp_path)], VARIANTS, ["nominal"], 120.0, seas)
    assert sorted((r["variant"], r["sea"]) for r in runs) == [("base", "a"), ("base", "b"), ("x", "a"), ("x", "b")]
    # two files may hold the variants between them, on the same seas
    base_only = json.loads(earlier_run(tmp_path).read_text())
    base_only["runs"] = [r for r in base_only["runs"] if r["variant"] == "base"]
    x_only = json.loads(earlier_run(tmp_path).read_text())
    x_only["runs"] = [r for r in x_only["runs"] if r["variant"] == "x"]
    (tmp_path / "b.json").write_text(json.dumps(base_only))
    (tmp_path / "x.json").write_text(json.dumps(x_only))
    assert len(tune_law.merged_runs([tmp_path / "b.json", tmp_path / "x.json"], VARIANTS, ["nominal"], 120.0,
                                    seas)) == 4


@pytest.mark.parametrize("change, message", [
    ({"duration": 240.0}, "not a tune_law run of 120 s"),
    ({"overrides": (("k", 2.0),)}, "has the overrides"),
    ({"seas": ("a", "Hs 0.35 Tp 1.7 s3")}, "there already"),
])
def test_an_earlier_run_that_does_not_match_is_refused(tmp_path, change, message):
    path = earlier_run(tmp_path, **change)
    with pytest.raises(ValueError, match=message):
        tune_law.merged_runs([path], VARIANTS, ["nominal"], 120.0, [Sea(0.35, 1.7, 3)])


def test_an_earlier_run_missing_a_variants_sea_is_refused(tmp_path):
    path = earlier_run(tmp_path)
    data = json.loads(path.read_text())
    data["runs"] = [r for r in data["runs"] if (r["variant"], r["sea"]) != ("x", "b")]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="not each there once on the same seas"):
        tune_law.merged_runs([path], VARIANTS, ["nominal"], 120.0, [Sea(0.35, 1.7, 3)])
    with pytest.raises(ValueError, match="not each there once on the same seas"):  # the same file twice
        tune_law.merged_runs([earlier_run(tmp_path), earlier_run(tmp_path)], VARIANTS, ["nominal"], 120.0, [])


def test_held_out_seeds_are_refused_as_tuning_seeds(capsys):
    with pytest.raises(SystemExit):
        tune_law.main(["--variant", "base", "--cases", "nominal", "--seeds", "3", "301"])
    assert "not disjoint from the held-out seas" in capsys.readouterr().err


def test_the_per_case_differences_add_up_to_the_score_and_count_the_seas_a_variant_changed():
    seas, cases = ("a", "b", "c"), ("nominal", "driver +20 %")
    base = {(c, s): (0.9, 5.0) for c in cases for s in seas}
    other = dict(base)
    other["driver +20 %", "a"] = (0.95, 5.4)  # two seas of one case changed, one of them by nothing in the score
    other["driver +20 %", "b"] = (0.9 + 0.1, 5.0 - 0.4)
    runs = rows("base", base) + rows("other", other)
    per = tune_law.paired_by_case(runs, "base", "other", cases)
    assert per["nominal"] == {"delta": 0.0, "standard_error": 0.0, "seas": 3, "changed": 0}
    driver = per["driver +20 %"]
    assert driver["changed"] == 2 and driver["seas"] == 3
    assert driver["delta"] == pytest.approx((0.05 + 0.4 / tune_law.POWER_SCALE) / 3)
    total, _, _ = tune_law.paired_difference(runs, "base", "other")
    assert sum(e["delta"] for e in per.values()) == pytest.approx(total, abs=1e-12)
    with pytest.raises(ValueError, match="not run on the same seas"):
        tune_law.paired_by_case(runs[:-1], "base", "other", cases)
