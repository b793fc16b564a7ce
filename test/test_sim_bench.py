"""bench/bench_sim.py runs on a tiny case and reports what docs/benchmarks.md records (not a timed test)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

BENCH = Path(__file__).resolve().parent.parent / "bench" / "bench_sim.py"


def test_bench_sim_smoke_reports_ping_pong_lockstep_and_real_time_figures():
    r = subprocess.run([sys.executable, str(BENCH), "--smoke"], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    result = json.loads(r.stdout.splitlines()[0])
    pp, lock, rt = result["ping_pong"], result["lockstep"], result["real_time"]
    assert pp["round_trips"] == 500 and pp["rate_hz"] > 50
    # every period published; under load a best-effort joint_states may be lost now and then (one timeout each)
    assert 195 <= lock["samples"] <= 201 and lock["command_timeouts"] <= 2
    # the ping-pong and the lockstep run are measured one after the other: under load the ping-pong can be
    # starved alone (404 round trips/s against 758 lockstep periods/s, a fraction of 1.88, under two busy
    # loops), so the fraction is only checked for its definition
    assert lock["real_time_factor"] > 0.2
    assert lock["fraction_of_ping_pong"] == pytest.approx(lock["periods_per_s"] / pp["rate_hz"], rel=1e-9)
    assert 390 <= rt["samples"] <= 401 and 0.8 < rt["real_time_factor"] < 1.05  # paced by the wall clock
    # pacing figures: a period is missed when its publication is more than one period (5 ms) late
    assert 0.0 <= rt["lateness_p99_ms"] <= rt["lateness_max_ms"] < 1e3 * rt["duration"]
    assert rt["deadline_misses"] <= 0.25 * rt["samples"], rt["deadline_misses"]  # fell behind: all missed
    if rt["deadline_misses"]:
        assert rt["lateness_max_ms"] > 5.0 - 0.001
    else:
        assert rt["lateness_max_ms"] <= 5.0 + 0.001
    assert "| lockstep 200 Hz |" in r.stdout and "| real time 200 Hz" in r.stdout
