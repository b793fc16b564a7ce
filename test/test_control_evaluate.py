"""``gyropto evaluate`` (gyropto_ros/jobs/evaluate.py): the verdict logic, and one short closed-loop case."""

import math

import pytest

from gyropto_ros.jobs.evaluate import Case, run_case, summarise


def row(policy, retention, power, sea="s", seed=1):
    return {"sea": sea, "seed": seed, "policy": policy, "retention": retention, "mean_power": power,
            "power_cov": 0.1, "mean_cc": 0.01}


def test_verdict_passes_when_the_law_beats_0052_and_no_fixed_cc_dominates():
    results = [row("law", 0.9, 4.0), row("fixed 0.052", 0.4, 2.0), row("fixed 0.01", 0.95, 3.5),
               row("fixed 0.1", 0.3, 4.5)]
    v = summarise(results)["verdict"]
    assert v["pass"] and v["dominated_by"] == []
    assert v["seas_where_fixed_0.052_loses_sync"] == ["s seed 1"]


def test_verdict_fails_when_a_fixed_cc_is_better_on_both_retention_and_power():
    results = [row("law", 0.9, 4.0), row("fixed 0.052", 0.4, 2.0), row("fixed 0.01", 0.92, 4.1)]
    v = summarise(results)["verdict"]
    assert not v["pass"] and v["dominated_by"] == ["fixed 0.01"]


def test_verdict_fails_when_fixed_0052_never_loses_sync():
    results = [row("law", 1.0, 4.0), row("fixed 0.052", 0.95, 3.9)]
    assert not summarise(results)["verdict"]["pass"]


def test_a_short_law_run_in_the_two_harmonic_sea_keeps_sync_with_a_bounded_cc():
    """25 s of the closed loop (model + sensor model + Controller): in sync after the skip window, the
    law's c_c inside the configured range, the power positive (≈ 3–4 W in sync, docs/model.md)."""
    r = run_case(Case("two_harmonic", 0, 0, 0, 0, "law", 0.052, 25.0))
    assert r["retention"] == pytest.approx(1.0, abs=1e-9)
    assert 2.5 < r["mean_power"] < 5.0
    assert 0.005 <= min(r["trace_cc"]) and max(r["trace_cc"]) <= 0.2
    assert math.isfinite(r["power_cov"])
