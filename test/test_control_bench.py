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
