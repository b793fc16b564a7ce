"""SimCore, the simulator's ROS-free logic: η stream, excitation, clamping, waits, stepping, parameters."""

import math

import numpy as np
import pytest
from sim_helpers import ShiftConverter, feed, make_core

from gyropto_ros.config import ConfigError
from gyropto_ros.sim import CouplingLimiter, SimConfig, WaveStream, parameter_defaults
from gyropto_ros.levels import ERROR, OK, WARN

PARAMS = dict(parameter_defaults(), command_timeout=1.0, velocity_noise=[0.01] * 5)  # config/sim.yaml + device


# ---- the η stream ---------------------------------------------------------------------------------------
def stream(**kw):
    return WaveStream(ShiftConverter(**kw), 0.02, max_abs_elevation=5.0)


def test_non_finite_absurd_off_grid_and_late_samples_are_rejected_and_counted():
    w = stream()
    assert w.add(0.0, 0.1) is None
    assert w.add(0.02, float("nan")) == "non-finite"
    assert w.add(0.02, float("inf")) == "non-finite"
    assert w.add(float("nan"), 0.1) == "non-finite"
    assert w.add(0.02, 7.0) == "absurd"
    assert w.add(0.0301, 0.1) == "off-grid"
    assert w.add(0.02, 0.2) is None
    assert w.add(0.02, 0.2) == "duplicate"  # re-sent: not a rejection
    assert w.add(0.02, 0.3) == "late"  # the same stamp with another value
    assert w.add(0.0, 0.2) == "late"
    assert (w.rejected_non_finite, w.rejected_absurd, w.rejected_off_grid, w.rejected_late) == (3, 1, 1, 2)
    assert w.rejected == 7 and w.accepted == 2 and w.duplicates == 1 and w.received == 10
    assert w.last_stamp == pytest.approx(0.02)


def test_samples_stamped_far_ahead_of_the_sim_clock_are_rejected_as_ahead():
    w = WaveStream(ShiftConverter(), 0.02, 5.0, max_lead=60.0)
    assert w.add(1.797e9, 0.1, now=0.0) == "ahead"  # a wall-clock stamp
    assert w.add(59.98, 0.1, now=0.0) is None
    assert w.rejected_ahead == 1


def test_a_gap_in_the_stream_holds_the_last_good_sample():
    w = stream()
    w.add(0.0, 0.1)
    w.add(0.02, 0.2)
    w.add(0.10, 0.5)  # 0.04, 0.06, 0.08 missing (e.g. rejected NaNs)
    assert w.gap_samples == 3
    eta = [w.elevation(0.02 * k) for k in range(6)]
    np.testing.assert_array_equal(eta, [0.1, 0.2, 0.2, 0.2, 0.2, 0.5])
    assert w.last_index == 5  # nothing held: the window ends at the last sample


def test_coverage_needs_the_preview_beyond_the_end_of_the_period():
    w = stream(preview=0.1)  # 5 samples of preview
    for k in range(0, 11):  # up to 0.20 s
        w.add(k * 0.02, 0.0)
    assert w.covers(0.08)  # ceil(0.08/0.02) = 4, + 1 (the slope of the last interval) + 5 = 10 ≤ 10
    assert not w.covers(0.081)
    w.add(0.22, 0.0)
    assert w.covers(0.081)


def test_incremental_excitation_equals_the_table_of_the_whole_record():
    conv = ShiftConverter()
    w = WaveStream(conv, 0.02, 5.0)
    t = np.arange(0, 601) * 0.02
    eta = 0.1 * np.cos(np.pi * t) + 0.05 * np.sin(2.1 * t)
    for ti, e in zip(t, eta, strict=True):
        w.add(ti, e)
    # batch: still water before 0 (zero-padded history), the table of the whole record
    pad = round(conv.history / 0.02)
    pad += 1  # one more still-water sample: the cubic slope at t = 0
    full = conv.table(np.concatenate((-0.02 * np.arange(pad, 0, -1), t)), np.concatenate((np.zeros(pad), eta)))
    T = 0.005
    for k in range(0, 2000):
        ex, held = w.excitation(k * T, (k + 1) * T)
        assert not held
        tq = k * T + np.array([0, 0.0025, 0.005])
        np.testing.assert_allclose(ex.moments(tq), full.moments(tq), rtol=0, atol=1e-9)
    assert conv.calls < 2000 / 4 + 5  # one table call per new grid point at most


def test_excitation_beyond_the_last_sample_holds_it_and_says_so():
    conv = ShiftConverter(g1=1.0, g3=1.0)
    w = WaveStream(conv, 0.02, 5.0)
    for k in range(0, 11):
        w.add(k * 0.02, 0.01 * k)  # last η = 0.1 at 0.2 s
    ex, held = w.excitation(0.18, 0.185)  # needs η to 0.2 + 0.02 + 0.1 s
    assert held
    m1, m3 = ex.moments(0.18)
    assert m1 == pytest.approx(0.1)  # η(0.28) held at 0.1
    # once the samples arrive the moments are recomputed from them
    for k in range(11, 20):
        w.add(k * 0.02, 0.01 * k)
    ex, held = w.excitation(0.18, 0.185)
    assert not held
    assert ex.moments(0.18)[0] == pytest.approx(0.14)  # η(0.28) = 0.01 · 14


def test_still_water_is_assumed_before_the_first_sample():
    conv = ShiftConverter(g1=1.0, g3=1.0)
    w = WaveStream(conv, 0.02, 5.0)
    for k in range(0, 20):
        w.add(k * 0.02, 1.0)
    ex, _ = w.excitation(0.0, 0.005)
    m1, m3 = ex.moments(0.0)
    assert (m1, m3) == (pytest.approx(1.0), pytest.approx(0.0))  # η(+0.1) = 1, η(−0.06) = 0


# ---- the coupling ---------------------------------------------------------------------------------------
def test_coupling_outside_the_hardware_range_is_clamped_and_counted():
    c = CouplingLimiter(0.01, 0.2, 0.052)
    assert c.command(0.5) and c.applied == 0.2
    assert c.command(-1.0) and c.applied == 0.01
    assert c.command(0.1) and c.applied == 0.1
    assert c.clamped == 2 and c.received == 3


def test_non_finite_coupling_is_rejected_and_the_last_good_value_held():
    c = CouplingLimiter(0.0, 0.2, 0.052)
    c.command(0.08)
    assert not c.command(float("nan"))
    assert not c.command(float("-inf"))
    assert c.applied == 0.08 and c.rejected == 2


# ---- waits ----------------------------------------------------------------------------------------------
def test_free_run_after_consecutive_command_timeouts_and_waiting_resumes_on_a_command():
    core = make_core(command_timeout=0.5, command_timeouts_before_free_run=3)
    assert core.wait_for_command
    for _ in range(2):
        core.note_command_timeout()
    assert core.wait_for_command and not core.free_running
    core.note_command_timeout()
    assert not core.wait_for_command and core.free_running
    level, message, values = core.diagnostics()
    assert values["command_timeouts"] == 3 and values["free_running"] is True
    assert "no commands" in message and level >= WARN
    core.on_command(0.06)
    assert core.wait_for_command and not core.free_running
    assert core.coupling.applied == 0.06


def test_command_timeout_zero_means_open_loop_without_waiting():
    core = make_core(command_timeout=0.0)
    assert not core.wait_for_command and not core.free_running


def test_a_wave_stall_is_counted_once_held_and_cleared_when_samples_return():
    core = make_core()
    feed(core, 0.3)
    assert core.waves_ready()
    while core.waves_ready():  # until the preview (0.1 s) runs out
        core.sample()
        core.step()
    assert core.time == pytest.approx(0.18) and core.held_periods == 0  # [0.175, 0.18] was the last covered
    core.note_wave_stall()
    core.note_wave_stall()
    assert core.wave_stalls == 1 and core.wave_stalled and not core.wait_for_waves
    s = core.sample()
    core.step()
    assert s.waves_held and core.held_periods == 1
    level, message, values = core.diagnostics()
    assert level == ERROR and "stalled" in message and values["wave_stalled"] is True
    feed(core, 1.0, start=0.32)
    assert not core.wave_stalled and core.wait_for_waves


def test_diagnostics_ok_when_running_clean_and_warn_before_the_first_wave():
    core = make_core()
    assert core.diagnostics()[0] == WARN and "waiting for wave" in core.diagnostics()[1]
    feed(core, 1.0)
    core.sample()
    core.step()
    assert core.diagnostics()[0] == OK


def test_real_time_lateness_of_more_than_a_period_is_a_deadline_miss():
    core = make_core(mode="real_time")
    assert not core.note_lateness(0.0002)
    assert not core.note_lateness(0.0049)
    assert core.note_lateness(0.012)
    assert core.deadline_misses == 1
    assert core.lateness_quantile(0.5) == pytest.approx(0.0049)
    assert core.diagnostics()[2]["lateness_max_ms"] == "12.000"


# ---- stepping -------------------------------------------------------------------------------------------
def test_core_steps_agree_with_a_batch_simulate_of_the_same_samples_and_cc():
    from gyropto_ros.model import simulate

    core = make_core(initial_ring=3.5, initial_ring_speed=-math.pi, coupling_cc_initial=0.07)
    eta = lambda t: 0.1 * np.cos(np.pi * t) + 0.08 * np.cos(0.8 * np.pi * t + 0.7)  # noqa: E731
    feed(core, 3.0, eta)
    truth = []
    for _ in range(400):  # 2 s
        truth.append(core.sample().velocities)
        core.step()
    conv = core.waves.converter
    t = np.arange(-4, 151) * 0.02  # still water before 0: history + one sample for the cubic slope
    batch_ex = conv.table(t, np.where(t < 0, 0.0, eta(t)))
    x0 = core.model.initial_state(ring=3.5, ring_speed=-math.pi)
    res = simulate(core.model, batch_ex, 2.0, control_period=0.005, coupling_cc=0.07, x0=x0, step=1e-3)
    np.testing.assert_allclose(np.array(truth), res.velocities[:400], rtol=1e-9, atol=1e-9)


def test_sample_measures_with_the_sensor_model_and_keeps_the_truth_clean():
    core = make_core(encoder_counts=(1024,) * 5, velocity_noise=(0.05,) * 5, sensor_seed=3)
    feed(core, 1.0)
    s = core.sample()
    res = 2 * math.pi / 1024
    assert np.all(np.abs(s.measured_positions - s.positions) <= res / 2 + 1e-12)
    assert 0 < np.max(np.abs(s.measured_velocities - s.velocities)) < 0.3
    np.testing.assert_array_equal(s.positions, core.model.joint_positions(core.x))


def test_effort_carries_excitation_moments_and_pto_torques():
    core = make_core(initial_ring_speed=-math.pi)
    feed(core, 1.0, eta=lambda t: 0.1)
    s = core.sample()
    assert s.effort[0] == pytest.approx(1000.0 * 0.1)  # ShiftConverter g1 η
    x, N = core.x, core.model.device.gear_ratio
    mc = core.model.coupling_torque(x, 0.052)
    mg = core.model.device.generator_cg * core.model.generator_speed(x)
    np.testing.assert_allclose(s.effort[2:], [N * mc, mc, -mc - mg])
    assert s.generator_power == pytest.approx(core.model.device.generator_cg * (N * math.pi) ** 2)


def test_duration_reached_finishes_the_run():
    core = make_core(duration=0.02)
    feed(core, 1.0)
    for _ in range(4):
        assert not core.finished
        core.sample()
        core.step()
    assert core.finished and core.time == pytest.approx(0.02)


# ---- parameters -----------------------------------------------------------------------------------------
def test_parameters_build_a_config():
    c = SimConfig.from_parameters(PARAMS)
    assert c.control_period == pytest.approx(0.005) and c.substeps == 5
    assert c.sensor.encoder_counts == (4096,) * 5 and c.sensor.velocity_noise == (0.01,) * 5


@pytest.mark.parametrize("key, value, message", [
    ("control_rate", -5.0, r"control_rate = -5.0 in sim_node parameters: must be > 0"),
    ("mode", "fast", r"mode = 'fast' in sim_node parameters: must be one of lockstep, real_time"),
    ("dof", 5, r"dof = 5 in sim_node parameters: must be <= 4"),
    ("coupling_cc_max", -0.1, r"coupling_cc_max = -0.1 in sim_node parameters: must be > 0"),
    ("coupling_cc_max", 0.0, r"coupling_cc_max = 0.0 in sim_node parameters: must be > 0"),
    ("coupling_cc_initial", 0.9, r"coupling_cc_initial = 0.9 in sim_node parameters: must be <= 0.5"),
    ("physics_step", 0.01, r"physics_step = 0.01 in sim_node parameters: must be <= 0.005"),
    ("encoder_counts", [4096] * 4, r"encoder_counts = .* must be a list of 5 entries"),
    ("velocity_noise", [-1.0] * 5, r"velocity_noise = -1.0 in sim_node parameters: must be >= 0"),
    ("wave_sample_rate", float("nan"), r"wave_sample_rate = nan in sim_node parameters: must be finite"),
    ("command_timeouts_before_free_run", 0, r"command_timeouts_before_free_run = 0 .*must be >= 1"),
    ("real_time_priority", 120, r"real_time_priority = 120 in sim_node parameters: must be <= 99"),
])
def test_malformed_parameters_are_config_errors_naming_parameter_value_and_range(key, value, message):
    with pytest.raises(ConfigError, match=message):
        SimConfig.from_parameters(dict(PARAMS, **{key: value}))


def test_three_dof_core_has_a_rigid_flywheel_and_agrees_with_batch():
    from gyropto_ros.model import simulate

    core = make_core(dof=3, initial_ring=3.5, initial_ring_speed=-math.pi)
    feed(core, 2.0)
    rows = []
    for _ in range(100):
        s = core.sample()
        rows.append(s.velocities)
        assert s.positions[4] == s.positions[3] and s.velocities[4] == s.velocities[3]  # flywheel = spin axis
        assert s.effort[3] == s.effort[4] == pytest.approx(-core.model.device.generator_cg * s.velocities[3])
        core.step()
    t = np.arange(-4, 101) * 0.02
    table = core.waves.converter.table(t, np.where(t < 0, 0.0, 0.1 * np.cos(np.pi * t)))
    x0 = core.model.initial_state(ring=3.5, ring_speed=-math.pi)
    res = simulate(core.model, table, 0.5, control_period=0.005, x0=x0, step=1e-3)
    np.testing.assert_allclose(np.array(rows), res.velocities[:100], rtol=1e-9, atol=1e-9)
