"""scripts/driver_gain_probe.py: what it reports of the driver-gain estimate, and the overrides it accepts."""

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))

import driver_gain_probe  # noqa: E402


def run(case, estimates, start=0.0, mode="tracking"):
    return {"case": case, "samples": [(start + k, g, mode) for k, g in enumerate(estimates)]}


def test_the_summary_judges_the_samples_after_the_cut_and_the_error_from_the_case_s_own_gain():
    rows = [run("nominal", [1.5, 1.02, 0.98, math.nan]),  # the first sample (t 0) is before the cut
            run("nominal", [1.1, 1.1], start=10.0, mode="not tracking"),  # not tracking: not judged
            run("driver +20 %", [0.0, 1.3, 1.1], start=0.0)]
    s = driver_gain_probe.summarise(rows, ["nominal", "driver +20 %"], [0.05, 0.15], after=1.0)
    assert s["nominal"]["samples"] == 2 and s["nominal"]["rms_error"] == pytest.approx(0.02)
    assert s["nominal"]["0.05"] == {"share": 0.0, "runs_warned": 0}
    # the driver case's error is from 1.2, its warning's distance from 1
    assert s["driver +20 %"]["rms_error"] == pytest.approx(0.1)
    assert s["driver +20 %"]["0.15"] == {"share": 0.5, "runs_warned": 1}  # 1.1 is within 0.15 of 1
    assert s["driver +20 %"]["0.05"]["share"] == 1.0


@pytest.mark.parametrize("argv, message", [
    (["--seas", "held-out", "--set", "law_identify_rate_span=8"], "only on the tuning seas"),
    (["--set", "law_identify_rate_span=0"], "must be >= 1"),
    (["--set", "no_such_parameter=1"], "unknown parameter"),
    (["--set", "law_identify_rate_span"], "not KEY=VALUE"),
])
def test_an_override_is_refused_before_any_run_on_held_out_seas_or_when_the_controller_refuses_it(
        argv, message, capsys, monkeypatch):
    monkeypatch.setattr(driver_gain_probe, "run_jobs", lambda *a, **k: pytest.fail("a run was started"))
    with pytest.raises(SystemExit) as e:
        driver_gain_probe.main(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err
