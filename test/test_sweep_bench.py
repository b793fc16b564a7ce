"""bench/bench_sweep.py runs on a tiny case and reports what docs/benchmarks.md records."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "bench" / "bench_sweep.py"


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                    reason="sweep set absent (distributed): pip install -r requirements-sweep-core.txt")
def test_bench_sweep_smoke_run_reports_rates_speedup_overhead_and_the_full_sweep_time():
    out = subprocess.run([sys.executable, str(BENCH), "--quick"], check=True, capture_output=True, text=True,
                         timeout=280).stdout
    report = json.loads(out.splitlines()[0])
    assert report["cells"] == 8 and report["strategies"] == 8 and report["duration_s"] == 25.0
    for key in ("plain_loop_s", "dask_1_worker_s", "dask_2_workers_s"):
        assert report[key] > 0
    assert report["speedup_1_to_2"] == report["dask_1_worker_s"] / report["dask_2_workers_s"]
    assert report["dask_overhead"] == report["dask_1_worker_s"] / report["plain_loop_s"] - 1.0
    full = report["full_sweep"]
    assert full["cells"] == 2400 and "2-worker round" in full["from"]
    assert report["plain_loop_s"] == min(report["rounds_s"]["plain"])
    assert full["extrapolated_s"] == pytest.approx(report["dask_2_workers_s"] * 300 * 600 / 25.0)
    # The smoke run's law cell lasts a fraction of a second, so its ceiling is noise (2.59 seen on a loaded
    # machine): only its definition is checked here, its value belongs to the full benchmark.
    ceiling = 2 * min(report["rounds_s"]["law_alone"]) / min(report["rounds_s"]["law_pair"])
    assert report["machine_ceiling_1_to_2"] == ceiling
    assert report["speedup_of_ceiling"] == report["speedup_1_to_2"] / ceiling
    assert "speed-up 1 -> 2 workers" in out and "full sweep" in out and "the machine's ceiling" in out
