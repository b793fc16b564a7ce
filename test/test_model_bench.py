"""bench/bench_model.py runs on a tiny case and reports what docs/benchmarks.md records."""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent / "bench" / "bench_model.py"


def test_bench_model_smoke_run_reports_a_4dof_jonswap_run_with_radiation_states():
    out = subprocess.run([sys.executable, str(BENCH), "--duration", "2", "--repeat", "1"], check=True,
                         capture_output=True, text=True, timeout=240).stdout
    report = json.loads(out.splitlines()[0])
    assert report["n_states"] == 8 + 8  # 4-DOF + two order-4 radiation fits
    assert report["n_components"] >= 200 and report["duration_s"] == 2.0
    assert report["step_s"] == 1e-3 and report["control_period_s"] == 0.005
    assert report["rtf_model"] > 0 and report["rtf_end_to_end"] > 0
    assert report["model_seconds"] < report["end_to_end_seconds"] + 1.0
    assert "real-time factor" in out
