"""report: the summary numbers of a run with known answers, the table, and the plots (no ROS)."""

import math

import numpy as np
import pytest

from gyropto_ros.jobs.report import RunRecord, format_summary, summarize, write_plots

W0 = 2 * math.pi / 3.0  # rad/s, a 3 s wave


def known_run(n_seconds=100.0, rate=200.0, **overrides):
    t = np.arange(0, n_seconds, 1 / rate)
    fields = dict(
        t=t,
        ring_speed=np.full(t.shape, W0),
        flywheel_speed=np.full(t.shape, 40.0),
        spin_axis_speed=np.full(t.shape, 38.0),
        generator_power=100.0 + 10.0 * np.sin(2 * math.pi * t / 3.0),
        cc_command=np.full(t.shape, 0.5),
        cc_applied=np.where(t < n_seconds / 2, 0.4, 0.5),  # clamped for the first half
        slip_true=np.full(t.shape, 2.0),
        slip_estimate=np.full(t.shape, 2.0) + np.where(np.arange(t.size) % 2 == 0, 0.1, -0.1),
        omega0=W0,
        source="synthetic",
    )
    fields.update(overrides)
    return RunRecord(**fields)


def test_summary_numbers_of_a_known_run():
    s = summarize(known_run(), wall_time=10.0)
    assert s["duration"] == pytest.approx(100.0 - 0.005, abs=1e-9)
    # 33 whole periods and 1 s more: the leftover adds ∫₀¹ 10 sin(2πt/3) dt = 15/π·(1 − cos(2π/3)) over 99.995 s
    assert s["mean_power"] == pytest.approx(100.0 + 15 / math.pi * 1.5 / 99.995, abs=1e-3)
    assert s["power_cov"] == pytest.approx(10.0 / math.sqrt(2) / 100.0, rel=1e-2)
    assert s["sync_retention"] == pytest.approx(1.0, abs=1e-12)
    assert s["loss_of_sync_time"] is None
    assert s["cc_command_mean"] == pytest.approx(0.5) and s["cc_command_std"] == pytest.approx(0.0, abs=1e-12)
    assert s["cc_applied_min"] == pytest.approx(0.4) and s["cc_applied_max"] == pytest.approx(0.5)
    assert s["cc_clamped_fraction"] == pytest.approx(0.5, abs=1e-3)
    assert s["slip_rmse"] == pytest.approx(0.1, rel=1e-9)
    assert s["wall_time"] == 10.0
    assert s["real_time_factor"] == pytest.approx(9.9995, rel=1e-6)


def test_ring_that_stops_loses_sync_and_retention_drops():
    t = np.arange(0, 100, 0.005)
    run = known_run(ring_speed=np.where(t < 60.0, W0, 0.0))
    s = summarize(run)
    # the 10 s trailing mean leaves the ±25 % band 2.5 s after the stop (mean = 0.75 ω0)
    assert s["loss_of_sync_time"] == pytest.approx(62.5, abs=0.01)
    assert s["sync_retention"] == pytest.approx(0.625, abs=0.002)


def test_after_leaves_out_the_spin_up():
    t = np.arange(0, 100, 0.005)
    power = np.where(t < 20.0, 0.0, 100.0)
    run = known_run(generator_power=power)
    s_all, s_after = summarize(run), summarize(run, after=20.0)
    assert s_all["mean_power"] == pytest.approx(80.0, abs=0.1)
    assert s_after["mean_power"] == pytest.approx(100.0, abs=1e-9)
    assert s_after["power_cov"] == pytest.approx(0.0, abs=1e-12)


def test_run_without_omega0_or_slip_reports_them_unavailable():
    s = summarize(known_run(omega0=None, slip_estimate=None))
    assert s["sync_retention"] is None and s["slip_rmse"] is None and s["real_time_factor"] is None
    table = format_summary(s)
    assert "sync retention" in table and "—" in table


def test_run_record_rejects_mismatched_or_backward_arrays():
    with pytest.raises(ValueError, match="cc_applied"):
        known_run(cc_applied=np.zeros(3))
    with pytest.raises(ValueError, match="increasing"):
        known_run(n_seconds=0.01, t=np.array([0.0, 0.0]), ring_speed=np.zeros(2), flywheel_speed=np.zeros(2),
                  spin_axis_speed=None, generator_power=np.zeros(2), cc_command=np.zeros(2),
                  cc_applied=np.zeros(2), slip_true=None, slip_estimate=None)
    with pytest.raises(ValueError, match="omega0"):
        known_run(omega0=-1.0)


def test_applied_lagging_the_command_by_one_sample_is_not_clamping():
    t = np.arange(0, 10, 0.005)
    cmd = 0.01 + 0.001 * (np.arange(t.size) % 7)  # 0.010 ... 0.016, a new value every sample
    lagging = np.concatenate(([cmd[0]], cmd[:-1]))
    s = summarize(known_run(n_seconds=10, cc_command=cmd, cc_applied=lagging))
    assert s["cc_clamped_fraction"] == pytest.approx(0.0, abs=1e-12)
    clamped = summarize(known_run(n_seconds=10, cc_command=cmd, cc_applied=np.minimum(lagging, 0.013)))
    # clamped where the lagging value exceeds 0.013, unless this sample's command happens to be 0.013
    expected = np.mean((lagging > 0.013 + 1e-9) & (np.abs(cmd - 0.013) > 1e-9))
    assert expected == pytest.approx(3 / 7, abs=0.01)  # 0.014, 0.015, 0.016 of each 7
    assert clamped["cc_clamped_fraction"] == pytest.approx(expected, abs=1e-12)


def test_table_columns_line_up_with_combining_marks():
    lines = format_summary(summarize(known_run())).splitlines()[2:]
    import unicodedata

    ends = {sum(not unicodedata.combining(c) for c in line) for line in lines}
    assert len(ends) == 1, lines


def test_table_shows_every_quantity_with_its_unit():
    table = format_summary(summarize(known_run(), wall_time=10.0))
    for text in ("mean generator power [W]", "100", "power CoV", "0.071", "sync retention", "100.0%",
                 "c_c command mean [N m s]", "slip estimate RMSE [rad/s]", "0.1", "real-time factor", "10.00"):
        assert text in table, f"{text!r} not in\n{table}"


def test_plots_are_written_as_png(tmp_path):
    paths = write_plots(known_run(), tmp_path)
    assert sorted(p.name for p in paths) == ["coupling_cc.png", "power.png", "slip.png", "speeds.png"]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    no_slip = write_plots(known_run(slip_true=None, slip_estimate=None), tmp_path / "b")
    assert "slip.png" not in [p.name for p in no_slip]
