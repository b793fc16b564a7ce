"""scripts/tune_law.py: the score and the paired difference a variant's gain is judged by."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))

import tune_law  # noqa: E402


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
