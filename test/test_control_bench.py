"""bench/bench_controller.py runs on a tiny case and reports what docs/benchmarks.md records."""

import importlib.util
import math
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent / "bench" / "bench_controller.py"


def test_bench_controller_smoke_run_reports_percentiles_of_a_moving_law():
    spec = importlib.util.spec_from_file_location("bench_controller", BENCH)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    res = bench.bench(3.0)
    assert res["measurements"] == 601
    assert 0 < res["p50_us"] <= res["p99_us"] <= res["max_us"]
    assert math.isfinite(res["p99_us"]) and res["goal_p99_us"] == 200.0
    assert 0.0 <= res["fraction_cc_changed"] <= 1.0


def test_bench_controller_predictive_smoke_run_times_the_choices_on_a_worker_thread():
    spec = importlib.util.spec_from_file_location("bench_controller", BENCH)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    res = bench.bench(10.0, predictive=True)
    assert res["measurements"] == 2001 and 0 < res["p50_us"] <= res["p99_us"] <= res["max_us"]
    assert res["choices"] >= 1 and 0 < res["choice_p50_ms"] <= res["choice_max_ms"]  # the first at ~5 s
    assert 0.0 < res["fraction_during_choice"] <= 1.0 and math.isfinite(res["p99_us_during_choice"])
