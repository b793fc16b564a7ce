"""gyropto sweep: the cell runner, the hindsight search, the Dask engine (cache, retries, a worker killed
mid-sweep) and the outputs. Needs the sweep set (requirements-sweep.txt); the parts that need Dask or MHKiT
skip with the reason when it is absent."""

import dataclasses
import functools
import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gyropto_ros.jobs.sweep_cell import Cell, cell_key, hindsight_best_constant, load_sweep_config, run_cell

pytestmark = pytest.mark.slow
REQUIREMENTS = "pip install -r requirements-sweep.txt (./run.sh gyropto sweep does it on first use)"


def need(*modules):
    import importlib.util

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    return pytest.mark.skipif(bool(missing), reason=f"sweep set absent ({', '.join(missing)}): {REQUIREMENTS}")


def cell(strategy="fixed", cc=0.01, **kw):
    base = dict(hs=0.25, tp=1.4, gamma=3.3, seed=31, strategy=strategy, coupling_cc=cc, duration=80.0)
    return Cell(**{**base, **kw})


# ---- the runner and the hindsight search (no Dask) ---------------------------------------------------------
def test_run_cell_locks_in_an_energetic_short_sea_and_produces_nothing_in_a_flat_one():
    strong = run_cell(cell())
    assert strong["retention"] > 0.9 and strong["net_power"] > 2.0  # locked: ~6 W
    # in sync the stored energy only settles from the no-slip start to the slip c_g/(c_c + c_g): ~70 J here
    assert 0.0 < strong["mean_power"] - strong["net_power"] < 0.3 * strong["mean_power"]
    weak = run_cell(cell(hs=0.02, tp=2.3))
    assert weak["retention"] < 0.5
    assert weak["mean_power"] > 0.5 and weak["net_power"] < 0.1  # the flywheel's spin-down, not the sea
    assert weak["valid"] and weak["pitch_significant"] < math.radians(2)


def test_run_cell_runs_the_law_and_flags_a_sea_beyond_the_model():
    r = run_cell(cell("law", 0.052, hs=0.5, tp=1.8, duration=40.0))
    assert 0.005 <= r["mean_cc"] < 0.052  # the law moved off its start value
    assert not r["valid"] and "pitch" in r["problems"] and r["pitch_significant"] > math.radians(15)


def test_hindsight_golden_section_finds_the_peak_between_the_set_neighbours_with_its_budget():
    calls = []

    def run(c):  # a smooth power curve peaking at c_c = 0.013
        calls.append(c.coupling_cc)
        return {"net_power": 5.0 - (math.log(c.coupling_cc) - math.log(0.013)) ** 2}

    fixed = {cc: run(cell(cc=cc)) for cc in (0.005, 0.01, 0.02, 0.052)}
    calls.clear()
    h = dataclasses.replace(cell(), strategy="hindsight", search=((0.005, 0.01, 0.02, 0.052), 6))
    best = hindsight_best_constant(h, fixed, run)
    assert len(calls) == 6 and all(0.005 <= cc <= 0.02 for cc in calls)
    assert best["coupling_cc"] == pytest.approx(0.013, rel=0.05)
    assert best["net_power"] > fixed[0.01]["net_power"]
    none = hindsight_best_constant(dataclasses.replace(h, search=((), 0)), fixed, run)
    assert none["coupling_cc"] == 0.01 and len(calls) == 6  # best of the set only


def test_cache_key_changes_with_any_input_and_with_the_code_version():
    c = cell()
    assert cell_key(c, "v1") == cell_key(cell(), "v1")
    assert cell_key(c, "v1") != cell_key(c, "v2")
    assert cell_key(c, "v1") != cell_key(dataclasses.replace(c, seed=32), "v1")
    assert cell_key(c, "v1") != cell_key(dataclasses.replace(c, plant=(("generator_cg", 1.2),)), "v1")


def test_the_code_version_ignores_comments_and_docstrings_but_not_code():
    from gyropto_ros.jobs.sweep_cell import _code

    src = b'"""Module."""\nimport math\n\n\ndef f(x):\n    """Doc."""\n    return math.sqrt(x)  # why\n'
    reworded = (b'"""Module, reworded."""\nimport math\n\n# a note\ndef f(x):\n    """Other doc."""\n\n'
                b"    return math.sqrt(x)\n")
    assert _code(src) == _code(reworded)
    assert _code(src) != _code(src.replace(b"sqrt", b"exp"))
    assert _code(src) != _code(src.replace(b"return math.sqrt(x)", b'"""Doc."""\n    return math.sqrt(x)'))
    only_doc = b'def f():\n    """Doc."""\n'
    assert _code(only_doc) == _code(b"def f():\n    pass\n")
    assert _code(b"X = 'text'\n") != _code(b"X = 'other'\n")  # a string that is data counts


# ---- the Dask engine ------------------------------------------------------------------------------------
def fake_runner(folder, c):
    """A quick stand-in for run_cell: counts its runs per cell in ``folder``; the cell with seed 666 kills its
    worker process the first time; the one with seed 999 always raises."""
    mark = Path(folder) / f"{c.label}-{c.hs}-{c.tp}-{c.seed}".replace(" ", "_")
    runs = int(mark.read_text()) + 1 if mark.exists() else 1
    mark.write_text(str(runs))
    if c.seed == 666 and runs == 1:
        os.kill(os.getpid(), signal.SIGKILL)  # the worker dies mid-sweep, as on an OOM kill
    if c.seed == 999:
        raise RuntimeError("this cell always fails")
    return {"net_power": c.coupling_cc * 100 + c.hs, "retention": 1.0, "runs": runs}


@pytest.fixture(scope="module")
def client():
    pytest.importorskip("distributed", reason=f"sweep set absent: {REQUIREMENTS}")
    import cloudpickle

    from gyropto_ros.jobs.sweep import start_client

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import this test module
    c = start_client(None, workers=2)
    yield c
    c.close()
    c.cluster.close()


@need("dask", "distributed", "tqdm")
def test_a_killed_worker_and_a_failing_cell_lose_nothing_else_and_a_rerun_computes_only_what_is_missing(
        client, tmp_path):
    from gyropto_ros.jobs.sweep import CellCache, execute

    cells = []
    for seed in (1, 2, 666, 999):
        base = cell(seed=seed, duration=30.0)
        cells += [base.fixed(cc) for cc in (0.01, 0.02)]
        cells.append(dataclasses.replace(base, strategy="hindsight", search=((0.01, 0.02), 0)))
    runs = tmp_path / "runs"
    runs.mkdir()
    cache = CellCache(tmp_path / "cache", "test")
    logs = []
    results, failures = execute(cells, client, cache, functools.partial(fake_runner, runs), retries=1,
                                progress=False, log=logs.append)
    failed = {c for c in cells if c.seed == 999}
    assert set(failures) == failed, failures  # its two fixed cells, and its hindsight cell that needed them
    assert all("this cell always fails" in e for e in failures.values())
    assert set(results) == set(cells) - failed
    killed = cell(seed=666, duration=30.0)
    # each cell that killed its worker ran again (a third time if the other one's kill caught it running)
    assert results[killed.fixed(0.01)]["runs"] >= 2 and results[killed.fixed(0.02)]["runs"] >= 2
    assert int((runs / "fixed_0.01-0.25-1.4-999").read_text()) == 2  # tried, retried once, reported
    assert results[dataclasses.replace(killed, strategy="hindsight", search=((0.01, 0.02), 0))]["coupling_cc"] == 0.02
    assert sum(1 for _ in (tmp_path / "cache").rglob("*.json")) == len(results)

    counts = {p.name: int(p.read_text()) for p in runs.iterdir()}
    again, failures2 = execute(cells, client, cache, functools.partial(fake_runner, runs), retries=1,
                               progress=False, log=logs.append)
    assert set(failures2) == failed and again.keys() == results.keys()
    for p in runs.iterdir():  # only the failed cells ran again
        assert int(p.read_text()) == counts[p.name] + (2 if p.name.endswith("-999") else 0), p.name
    assert any("from the cache" in line and f"{len(results)} from the cache" in line for line in logs)


@need("dask", "distributed", "tqdm")
def test_the_engine_runs_the_real_cell_runner_on_a_local_cluster(client, tmp_path):
    from gyropto_ros.jobs.sweep import CellCache, execute

    c = cell(duration=25.0)
    h = dataclasses.replace(c, strategy="hindsight", search=((0.01, 0.02), 1))
    results, failures = execute([c, c.fixed(0.02), h], client, CellCache(tmp_path, "test"), progress=False,
                                log=lambda s: None)
    assert not failures
    assert results[c] == run_cell(c)  # deterministic: the worker's result is the local one
    assert results[h]["coupling_cc"] in [float(s.split(":")[0]) for s in results[h]["tried"].split(", ")]
    assert len(results[h]["tried"].split(", ")) == 3
    # the workers run without the nanny's MALLOC_TRIM_THRESHOLD_ (its trimming slowed a cell) and one-threaded
    envs = client.run(lambda: {k: os.environ.get(k) for k in ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS")})
    assert envs and all(e == {"MALLOC_TRIM_THRESHOLD_": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
                              "OMP_NUM_THREADS": "1"} for e in envs.values()), envs


# ---- outputs (MHKiT) --------------------------------------------------------------------------------------
@need("pyarrow", "xarray", "netCDF4", "mhkit")
def test_outputs_carry_units_and_the_annual_energy_is_power_times_occurrence_times_a_year(tmp_path):
    import pyarrow.parquet as pq
    import xarray as xr

    from gyropto_ros.jobs.envelope import write_outputs
    from gyropto_ros.jobs.sweep import make_grid, plan

    config = load_sweep_config()
    grid = make_grid(config, config.presets["small"])
    cells = plan(grid, config, [31], 200.0)
    power = {"law": 2.0, "hindsight": 3.0}
    results, failures = {}, {}
    for c in cells:
        if c.hs == round(grid.hs[0], 6) and c.tp == round(grid.tp[0], 6) and c.strategy == "law":
            failures[c] = "RuntimeError: boom"
            continue
        p = power.get(c.strategy, 1.0 + c.coupling_cc)
        results[c] = {"retention": 1.0, "mean_power": p, "net_power": p, "power_cov": 0.1, "mean_cc": 0.01,
                      "valid": c.hs < 0.3, "problems": "" if c.hs < 0.3 else "significant pitch 20°",
                      "pitch_significant": 0.1, "pitch_peak": 0.2, "yaw_significant": 0.1, "yaw_peak": 0.2,
                      "heave_significant": 0.1, "heave_peak": 0.2, "draft_significant": 0.05, "draft_peak": 0.1,
                      "radius": 0.25, "coupling_cc": 0.012 if c.strategy == "hindsight" else c.coupling_cc}
    meta = {"preset": "small", "seeds": [31], "duration": 200.0, "seconds": 1.0, "code_version": "test",
            "plant": {}}
    summary = write_outputs(tmp_path, grid, config, cells, results, failures, meta)
    year = 8766.0
    occ = grid.scatter.fraction()
    assert summary["aep"]["hindsight"]["aep_model_wh"] == pytest.approx(year * 3.0 * occ.sum(), rel=1e-9)
    law = year * 2.0 * (occ.sum() - occ[0, 0])  # the failed cell counts as producing nothing
    assert summary["aep"]["law"]["aep_model_wh"] == pytest.approx(law, rel=1e-9)
    assert summary["best_fixed"] == "fixed 0.052" and summary["seas_outside_model"] == 5
    assert summary["aep"]["law"]["aep_full_mwh"] == pytest.approx(law * 25 ** 3.5 * 1.025 / 1e6)
    schema = pq.read_schema(tmp_path / "cells.parquet")
    assert schema.field("net_power").metadata[b"units"] == b"W"
    assert json.loads(schema.metadata[b"gyropto_sweep"])["preset"] == "small"
    table = pq.read_table(tmp_path / "cells.parquet").to_pandas()
    assert len(table) == len(cells) and (table.status == "failed").sum() == 1
    ds = xr.open_dataset(tmp_path / "envelope.nc")
    assert ds.net_power.attrs["units"] == "W" and ds.pitch_significant.attrs["units"] == "rad"
    assert ds.net_power.dims == ("strategy", "hs", "tp", "seed") and int(ds.failed.sum()) == 1
    assert float(ds.occurrence.sum()) == pytest.approx(occ.sum())
    m = xr.open_dataset(tmp_path / "matrices.nc")
    np.testing.assert_allclose(m.power.sel(strategy="hindsight").values, 3.0, rtol=1e-9)
    np.testing.assert_allclose((m.capture_width * m.energy_flux).values, m.power.values, rtol=1e-9)
    assert m.capture_width.attrs["units"] == "m"
    assert (tmp_path / "envelope.png").stat().st_size > 10_000 and (tmp_path / "envelope_gain.png").exists()
    assert "boom" in (tmp_path / "summary.md").read_text()


def fake_sweep(monkeypatch, sweep, execute) -> list:
    """``sweep.run`` with ``execute`` in place of the engine and a client whose closing (and its cluster's) is
    recorded in the returned list."""
    closed = []

    class FakeCluster:
        def close(self):
            closed.append("cluster")

    class FakeClient:
        cluster = FakeCluster()

        def close(self):
            closed.append("client")

    monkeypatch.setattr(sweep, "missing_modules", lambda: [])
    monkeypatch.setattr(sweep, "start_client", lambda scheduler, workers: FakeClient())
    monkeypatch.setattr(sweep, "execute", execute)
    return closed


def test_an_interrupted_sweep_closes_its_cluster_and_exits_130_without_a_traceback(monkeypatch, capsys):
    import argparse

    from gyropto_ros.jobs import sweep

    def interrupted(cells, client, cache, **kwargs):
        raise KeyboardInterrupt

    closed = fake_sweep(monkeypatch, sweep, interrupted)
    p = argparse.ArgumentParser()
    sweep.add_arguments(p)
    assert sweep.run(p.parse_args(["--preset", "small", "--no-progress"])) == 130
    assert closed == ["client", "cluster"]
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("signum, hangup", [(signal.SIGTERM, signal.SIG_IGN), (signal.SIGHUP, signal.SIG_DFL)],
                         ids=["SIGTERM, started under nohup", "SIGHUP"])
def test_sigterm_or_sighup_ends_a_sweep_as_ctrl_c_does_and_the_handlers_are_restored(monkeypatch, capsys, signum,
                                                                                      hangup):
    """kill, systemd or a closed terminal: the cluster is closed, exit 128 + the signal, no traceback; a SIGHUP
    the process was started to ignore (nohup) stays ignored."""
    import argparse

    from gyropto_ros.jobs import sweep

    during = []

    def signalled(cells, client, cache, **kwargs):
        during.append(signal.getsignal(signal.SIGHUP))
        os.kill(os.getpid(), signum)
        time.sleep(5.0)  # the handler raises in this thread at once; reaching the end means it did not
        raise AssertionError("the signal did not stop the sweep")

    closed = fake_sweep(monkeypatch, sweep, signalled)
    p = argparse.ArgumentParser()
    sweep.add_arguments(p)
    term_before, hup_before = signal.getsignal(signal.SIGTERM), signal.signal(signal.SIGHUP, hangup)
    try:
        code = sweep.run(p.parse_args(["--preset", "small", "--no-progress"]))
        term_after, hup_after = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGHUP)
    finally:
        signal.signal(signal.SIGHUP, hup_before)
    assert code == 128 + signum
    assert closed == ["client", "cluster"]
    assert (during[0] == signal.SIG_IGN) == (hangup == signal.SIG_IGN)
    assert term_after == term_before and hup_after == hangup
    assert "Traceback" not in capsys.readouterr().err
