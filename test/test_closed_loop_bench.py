"""bench/bench_closed_loop.py runs on a tiny case and reports what docs/benchmarks.md records (not a timed test)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BENCH = Path(__file__).resolve().parent.parent / "bench" / "bench_closed_loop.py"
NODES = ("sim_node", "controller_node", "wave_node")
RATE = 200.0  # [Hz] the bench's control rate
PERIOD_MS = 1e3 / RATE


def _positive(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


def test_bench_closed_loop_quick_reports_lockstep_and_real_time_figures_of_the_real_nodes():
    r = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True, text=True, timeout=280)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    result = json.loads(r.stdout.splitlines()[0])
    pp, lock, rt = result["ping_pong"], result["lockstep"], result["real_time"]
    assert pp["round_trips"] == 500 and _positive(pp["rate_hz"])
    for key in ("periods_per_s", "real_time_factor", "fraction_of_ping_pong", "wall_s", "sim_s"):
        assert _positive(lock[key]), (key, lock[key])
    for run in (lock, rt):
        for node in NODES:
            assert _positive(run["cpu_percent_of_core"][node]), (node, run["cpu_percent_of_core"])
    assert 0.8 < rt["real_time_factor"] < 1.05  # paced by the wall clock
    for key in ("round_trip_p50_ms", "round_trip_p99_ms", "controller_leg_p50_ms", "publication_jitter_p99_ms"):
        assert _positive(rt[key]), (key, rt[key])
    assert rt["round_trip_p50_ms"] <= rt["round_trip_p99_ms"]
    assert rt["answered"] > 0.8 * rt["samples"] > 0
    # the sim's pacing figures, whole run: a period is missed when its publication is more than one period late
    periods = (rt["warmup"] + rt["duration"]) * RATE
    assert 0.0 <= rt["lateness_p99_ms"] <= rt["lateness_max_ms"] < 1e3 * (rt["warmup"] + rt["duration"])
    assert rt["deadline_misses"] <= 0.25 * periods, rt["deadline_misses"]  # a loop that fell behind misses all
    if rt["deadline_misses"]:
        assert rt["lateness_max_ms"] > PERIOD_MS - 0.001
    else:
        assert rt["lateness_max_ms"] <= PERIOD_MS + 0.001
    floor = result["contract_floor"]  # the contract's traffic without computation, measured in the same run
    assert floor["periods"] == 500 and _positive(floor["periods_per_s"])
    assert _positive(lock["fraction_of_contract_floor"])
    canary = rt["canary"]  # the machine's own wake-up stalls during the run
    assert canary["sleeps"] > 1000 and canary["overruns_over_period"] <= canary["sleeps"] // 10
    if canary["overruns_over_period"]:  # an overrun is a 1 ms sleep that took more than one period
        assert canary["max_ms"] > PERIOD_MS and canary["missed_periods"] >= canary["overruns_over_period"]
    else:
        assert canary["max_ms"] == 0.0 and canary["missed_periods"] == 0
    assert "| lockstep 200 Hz" in r.stdout and "| real time 200 Hz" in r.stdout
    assert "| contract traffic, no computation" in r.stdout and "machine stalls (canary" in r.stdout
