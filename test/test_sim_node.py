"""sim_node as a process, watched from outside: lockstep determinism, agreement with a batch run, bad input
(NaN η, c_c out of range, a stalled wave stream, a controller that goes away, malformed parameters), and
real-time pacing. The test drives the node with a wave feeder (the wave_node protocol) and a trivial
responder (one command per joint_states)."""

from __future__ import annotations

import math
import subprocess
import time

import numpy as np
import pytest
from sim_ros import Recorder, Responder, Spinner, WaveFeeder

from gyropto_ros.io.processes import interrupt, ros_arguments, start, wait_until

pytestmark = pytest.mark.ros

def sea(t: float) -> float:
    """η [m] of the preset ``two_harmonic`` (config/sea_states.yaml), what wave_node would publish."""
    from gyropto_ros.waves import load_sea_state

    global _SEA
    if _SEA is None:
        _SEA = load_sea_state("two_harmonic")
    return float(_SEA.elevation(t))


_SEA = None


class Run:
    """One sim_node process with a feeder, a responder and a recorder in this process."""

    def __init__(self, ctx, tmp_path, params, eta=sea, feeder=None, command=lambda t: 0.052, name="sim"):
        self.feeder = WaveFeeder(ctx, eta, **(feeder or {}))
        self.responder = Responder(ctx, command) if command is not None else None
        self.recorder = Recorder(ctx)
        nodes = [n for n in (self.feeder, self.responder, self.recorder) if n is not None]
        self.feeder.ready = lambda: self._matched()
        self.spinner = Spinner(ctx, *nodes)
        self.log_dir = tmp_path / name
        self.proc = start("sim_node", *ros_arguments(params), log_dir=self.log_dir)
        self.duration = params.get("duration")
        self.t0 = time.monotonic()

    def _matched(self) -> bool:
        """The sim's publishers and subscriptions all see ours (so nothing early is lost)."""
        r = self.recorder
        ok = all(r.count_publishers(f"/gyropto/{t}") > 0 for t in ("joint_states", "sim/truth", "generator/power"))
        ok = ok and self.feeder.count_subscribers("/gyropto/wave/elevation") > 0
        if self.responder is not None:
            ok = ok and self.responder.count_subscribers("/gyropto/coupling/cc_command") > 0
        return ok

    def log(self) -> str:
        return (self.log_dir / "sim_node.log").read_text(errors="replace")

    def wait_exit(self, timeout: float) -> int | None:
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            interrupt(self.proc)
            code = None
        self.wall = time.monotonic() - self.t0
        if code == 0 and self.duration is not None:
            # The sim exits once every reliable message is acknowledged, so the rest of the run is in this
            # process's queues: a starved spinner may still be working through the backlog of a free run.
            end = self.duration - 1e-9
            wait_until(lambda r=self.recorder: r.truth and r.truth[-1][0] >= end
                       and float(r.last_diagnostics().get("sim_time", "-inf")) >= end, 20.0)
        return code

    def close(self):
        if self.proc.poll() is None:
            interrupt(self.proc)
        self.spinner.stop()
        for n in (self.feeder, self.responder, self.recorder):
            if n is not None:
                n.destroy_node()


def finished_run(ctx, tmp_path, params, timeout=30.0, **kw) -> Run:
    run = Run(ctx, tmp_path, params, **kw)
    try:
        code = run.wait_exit(timeout)
        assert code == 0, f"sim_node exit {code}; log:\n{run.log()}"
    finally:
        run.close()
    return run


NOISY = dict(duration=1.0, sensor_seed=11, velocity_noise=[0.01, 0.01, 0.05, 0.5, 0.5],
             encoder_counts=[1024, 1024, 2048, 4096, 4096])


@pytest.fixture(scope="module")
def two_lockstep_runs(tmp_path_factory):
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        runs = [finished_run(ctx, tmp_path_factory.mktemp("lockstep"), NOISY, name=f"run{i}",
                             command=lambda t: 0.07) for i in range(2)]
    finally:
        rclpy.shutdown(context=ctx)
    return runs


def test_lockstep_runs_of_the_same_seed_give_identical_joint_states(two_lockstep_runs):
    a, b = (r.recorder.joint_states for r in two_lockstep_runs)
    assert len(a) == len(b) == 201  # t = 0, 5 ms, ..., 1 s
    assert a == b  # stamps, positions, velocities and efforts bit for bit
    assert [s[0] for s in a] == pytest.approx([0.005 * k for k in range(201)], abs=1e-9)
    truth = two_lockstep_runs[0].recorder.truth
    noise = np.array([s[2] for s in a]) - np.array([s[2] for s in truth])
    assert 0.3 < np.std(noise[:, 3]) < 0.7  # the sensor model is applied (σ = 0.5 rad/s on spin_axis)


def test_lockstep_truth_agrees_with_a_batch_run_of_the_same_samples_and_cc(two_lockstep_runs):
    from gyropto_ros.model import ElevationExcitation, build_plant, simulate
    from gyropto_ros.sim.config import parameter_defaults

    defaults = parameter_defaults()
    plant = build_plant(dof=4)
    model = plant.model
    conv = ElevationExcitation(plant.hydro, 0.02)
    nh = math.ceil(conv.history / 0.02 - 1e-9)
    # still water before the first sample: the history, plus one sample for the cubic slope at t = 0
    k = np.arange(-nh - 1, round((1.0 + 0.005 + conv.preview) / 0.02) + 2)
    stamps = 0.02 * k
    eta = np.where(k < 0, 0.0, [sea(t) for t in stamps])
    table = conv.table(stamps, eta)
    x0 = model.initial_state(ring=defaults["initial_ring"], ring_speed=defaults["initial_ring_speed"])
    res = simulate(model, table, 1.0, control_period=0.005, coupling_cc=0.07, x0=x0, step=1e-3)
    truth = two_lockstep_runs[0].recorder.truth
    vel = np.array([s[2] for s in truth])
    pos = np.array([s[1] for s in truth])
    np.testing.assert_allclose(vel, res.velocities, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(pos, res.positions, rtol=1e-7, atol=1e-8)
    cc = two_lockstep_runs[0].recorder.cc_applied
    assert cc[0] == pytest.approx(defaults["coupling_cc_initial"]) and set(cc[1:]) == {0.07}


def test_nan_inf_and_absurd_elevation_samples_are_rejected_counted_and_the_run_goes_on(ros_context, tmp_path):
    bad = {10: float("nan"), 11: float("inf"), 12: 100.0, 30: float("-inf")}
    run = finished_run(ros_context, tmp_path, dict(duration=0.5),
                       feeder=dict(override=lambda k: bad.get(k)))
    d = run.recorder.last_diagnostics()
    assert d["wave_rejected_non_finite"] == "3" and d["wave_rejected_absurd"] == "1"
    assert d["wave_samples_rejected"] == "4" and d["wave_gap_samples"] == "4"  # each held at the last good η
    assert len(run.recorder.truth) == 101
    assert np.all(np.isfinite([s[1] + s[2] + s[3] for s in run.recorder.truth]))
    assert any("4 wave samples rejected" in m for _, m, _ in run.recorder.diagnostics)


def test_cc_commands_outside_the_hardware_range_are_clamped_and_non_finite_ones_rejected(ros_context, tmp_path):
    def command(t):
        return 2.0 if t < 0.1 else (float("nan") if t < 0.2 else -1.0)

    run = finished_run(ros_context, tmp_path, dict(duration=0.3, coupling_cc_min=0.01, coupling_cc_max=0.2),
                       command=command)
    cc = run.recorder.cc_applied  # at t_k: the c_c applied over [t_k-1, t_k], i.e. the reply to sample k-1
    assert len(cc) == 61
    assert cc[1:21] == [0.2] * 20  # replies 2.0 to t = 0 ... 0.095
    assert cc[21:41] == [0.2] * 20  # NaN replies rejected: the last good value held
    assert cc[41:] == [0.01] * 20
    d = run.recorder.last_diagnostics()
    assert d["commands_clamped"] == "41" and d["commands_rejected"] == "20"  # 41: the reply to t = 0.3 s too


def test_a_stalled_wave_stream_is_reported_and_the_sim_runs_on_the_held_sample(ros_context, tmp_path):
    from gyropto_ros.model import ElevationExcitation, load_device, load_hydrodynamics

    preview = ElevationExcitation(load_hydrodynamics(load_device()), 0.02).preview
    stop = 0.5 + preview  # the last sample: coverage ends 0.5 s into the run
    run = finished_run(ros_context, tmp_path, dict(duration=1.0, wave_timeout=0.5),
                       feeder=dict(stop_at=stop))
    d = run.recorder.last_diagnostics()
    assert d["wave_stalls"] == "1" and d["wave_stalled"] == "True"
    assert 90 <= int(d["held_periods"]) <= 110  # ~0.5 s at 200 Hz
    level, message, _ = run.recorder.diagnostics[-1]
    assert level == 2 and "stalled" in message
    assert len(run.recorder.truth) == 201 and run.wall < 15.0


def test_a_controller_that_goes_away_costs_counted_timeouts_then_free_run_until_it_returns(ros_context, tmp_path):
    def command(t):
        return None if 0.3 <= t < 0.6 - 1e-9 else 0.06  # the controller is dead from 0.3 s to 0.6 s

    # The responder lives in this test process, which two busy loops can starve: a 1 s command timeout (at
    # 0.2 s it missed one outside the dead time), and 10 s of sim time: the free run goes as fast as the sim
    # computes, and in a 1 s run it once reached the end (0.6 → 1.0 s) before the starved responder's first
    # answer after the dead time could end it.
    run = finished_run(ros_context, tmp_path, dict(duration=10.0, command_timeout=1.0,
                                                   command_timeouts_before_free_run=3), command=command, timeout=60.0)
    d = run.recorder.last_diagnostics()
    assert d["command_timeouts"] == "3" and d["free_running"] == "False"
    # free run publishes as fast as it computes: a slow reader may lose some, the sim loses nothing
    assert d["periods"] == "2000" and run.recorder.truth[-1][0] == pytest.approx(10.0)
    assert d["coupling_cc_applied"] == "0.06"  # the returned controller's commands are applied again
    assert run.wall < 40.0


def test_real_time_mode_paces_sim_time_by_the_wall_clock_and_applies_commands_as_they_arrive(ros_context, tmp_path):
    # SCHED_FIFO as on the rig (if refused, the node warns and runs at normal priority)
    run = finished_run(ros_context, tmp_path, dict(mode="real_time", duration=2.0, real_time_priority=50),
                       command=lambda t: 0.05 if t < 1.0 else 0.15)
    d = run.recorder.last_diagnostics()
    assert d["periods"] == "400"
    truth = run.recorder.truth
    stamps = np.array([s[0] for s in truth])
    # a loaded test process may drop a few of a catch-up burst; what arrives is on the 5 ms grid, in order
    assert len(stamps) >= 300 and stamps[-1] == pytest.approx(2.0)
    assert np.all(np.diff(stamps) > 0) and np.allclose(np.round(stamps / 0.005) * 0.005, stamps, atol=1e-9)
    assert 2.0 < run.wall < 9.0  # 2 s of sim time take at least 2 s of wall time (plus start-up)
    # jitter is a benchmark figure (bench/bench_sim.py, goal p99 ≤ 1 ms); on a shared, loaded 2-core machine
    # only gross pacing failures fail here
    assert int(d["deadline_misses"]) <= 80  # ≤ 20 % of the periods more than one period late
    # the c_c applied at each stamp, from the spin-axis effort M_c = c_c (ϑ̇ − θ̇) of sim/truth
    slip = np.array([s[2][4] - s[2][3] for s in truth])
    ok = np.abs(slip) > 1e-3  # (no slip at t = 0)
    cc = np.array([s[3][3] for s in truth])[ok] / slip[ok]
    t = stamps[ok]
    switch = t[np.argmax(np.isclose(cc, 0.15, rtol=1e-6))]
    # The first 0.15 is applied when it arrives (zero-order hold), judged from when the responder sent it:
    # the sim time then is the last sim/truth published before (DDS source timestamps), because a starved
    # test process can send its reply to t = 1.0 s a quarter of a second late (seen under two busy loops).
    sent = next(wall for stamp, value, wall in run.responder.sent if value == 0.15)
    published = np.array(run.recorder.truth_published)
    sim_time_at_send = stamps[published <= sent].max()
    # (the reply to 1.0 s may leave before sim/truth of 1.0 s is published: hence 0.995)
    assert 0.995 <= sim_time_at_send < switch <= sim_time_at_send + 0.2, (sim_time_at_send, switch)
    assert np.allclose(cc[(t > 0.1) & (t <= 1.0)], 0.05, rtol=1e-6)
    assert np.allclose(cc[t >= switch], 0.15, rtol=1e-6)


def test_real_time_holds_the_last_sample_of_a_stalled_wave_stream_and_flags_it(ros_context, tmp_path):
    from gyropto_ros.model import ElevationExcitation, load_device, load_hydrodynamics

    preview = ElevationExcitation(load_hydrodynamics(load_device()), 0.02).preview
    run = finished_run(ros_context, tmp_path, dict(mode="real_time", duration=1.0),
                       feeder=dict(stop_at=0.5 + preview))
    d = run.recorder.last_diagnostics()
    assert d["periods"] == "200" and d["wave_stalls"] == "1" and d["wave_stalled"] == "True"
    assert 90 <= int(d["held_periods"]) <= 110  # the last ~0.5 s ran on the held sample
    assert run.recorder.diagnostics[-1][0] == 2 and "stalled" in run.recorder.diagnostics[-1][1]


@pytest.mark.parametrize("args, message", [
    (["-p", "control_rate:=-5.0"], "control_rate = -5.0"),
    (["-p", "mode:=fast"], "mode = 'fast'"),
    (["-p", "dof:=5"], "dof = 5"),
    (["-p", "coupling_cc_max:=-1.0"], "coupling_cc_max = -1.0"),
    (["-p", "encoder_counts:=[1, 2]"], "encoder_counts"),
    (["-p", "duration:=forever"], "duration"),
])
def test_malformed_parameters_refuse_to_start_with_exit_2_naming_the_parameter(args, message):
    proc = start("sim_node", "--ros-args", *args)
    try:
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = out.decode(errors="replace")
    assert proc.returncode == 2, text
    assert message in text
