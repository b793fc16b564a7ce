"""The pure Controller facing a rig: any clock, stamp faults named, the rate limit in arrival time, encoder
faults (stuck, glitch, noise), cc_applied reported or not."""

import math

import numpy as np
import pytest

from gyropto_ros.control import Controller, load_controller_config

CONFIG = load_controller_config()
SAFE = CONFIG.coupling_cc_safe
DT = 0.002  # a 500 Hz rig


def rig_stream(n, t0=0.0, dt=DT, spin=-70.8, slip=1.0, seed=0, noise=1e-4):
    """(stamp, arrival, wrapped encoder angles) of a steadily spinning device sampled every ``dt``, stamped on
    a clock that reads ``t0`` at the start (wall clock 1.8e9 s, a steady clock, sim time); arrival = stamp
    + 0.3 ms on the same clock."""
    rng = np.random.default_rng(seed)
    q = 2 * math.pi / CONFIG.counts_per_rev
    for k in range(n):
        t = k * dt
        pos = np.array([0.01, 0.02, spin * t / 22.54, spin * t, (spin + slip) * t]) + noise * rng.standard_normal(5)
        pos = (np.round(pos / q) * q + math.pi) % (2 * math.pi) - math.pi
        yield t0 + t, t0 + t + 3e-4, pos


def run_stream(ctrl, samples, applied=None):
    return [ctrl.on_measurement(s, p, applied, a) for s, a, p in samples]


def tracking_controller(n=1500, **config):
    ctrl = Controller(CONFIG.replace(**config) if config else CONFIG)
    samples = list(rig_stream(n + 2000, t0=1.8e9))
    run_stream(ctrl, samples[:n])
    assert ctrl.mode.value == "tracking" and ctrl.command < SAFE - 0.02, (ctrl.mode, ctrl.command)
    return ctrl, samples[n:]


# ---- clocks and stamps ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("t0", [1.8e9, 3456.789, 0.0], ids=["ROS/system time", "steady clock", "sim time"])
def test_any_clock_is_accepted_and_the_law_leaves_the_safe_value(t0):
    ctrl = Controller(CONFIG)
    outs = run_stream(ctrl, rig_stream(1500, t0=t0))
    assert all(o.accepted for o in outs) and ctrl.counters.rejected_measurements == 0
    assert outs[-1].diagnostics["mode"] == "tracking"
    assert outs[-1].coupling_cc < SAFE - 0.02  # the law moved it (nominal 0.013)


def test_zero_stamps_are_named_and_answered_with_the_safe_cc_within_the_watchdog_timeout():
    ctrl, rest = tracking_controller()
    arrival = rest[0][1]
    outs = [ctrl.on_measurement(0.0, p, None, arrival + DT * k) for k, (_, _, p) in enumerate(rest[:100])]
    assert "time jumped back" in outs[0].diagnostics["note"]  # the first zero stamp: a jump back to 0
    assert not any(o.accepted for o in outs[1:])
    assert "zero stamps" in outs[1].diagnostics["note"] and "header.stamp" in outs[1].diagnostics["note"]
    assert all(o.coupling_cc == SAFE for o in outs)  # the restart made it safe; it never freezes elsewhere
    stale = next(k for k, o in enumerate(outs) if o.diagnostics["mode"] == "stale")
    assert stale * DT <= CONFIG.watchdog_timeout + DT
    level, message, values = ctrl.diagnostics()
    assert level == 3 and values["coupling_cc"] == SAFE and "safe c_c 0.052 N m s" in message


@pytest.mark.parametrize("jump, kind", [(-5.0, "time jumped back by 4.998 s"), (+5.0, "time jumped forward by 5.002 s"),
                                        (+0.4, "clock step")])
def test_a_stamp_jump_restarts_the_estimate_names_it_and_commands_safe_until_trusted_again(jump, kind):
    ctrl, rest = tracking_controller()
    outs = run_stream(ctrl, [(s + jump, a, p) for s, a, p in rest[:700]])  # arrivals keep their pace
    assert kind in outs[0].diagnostics["note"] and kind in ctrl.last_reset_reason
    assert outs[0].coupling_cc == SAFE and outs[0].diagnostics["mode"] == "holding safe"  # at once
    steps = np.abs(np.diff([o.coupling_cc for o in outs]))
    assert np.all(steps <= CONFIG.coupling_cc_rate_max * (DT + 1e-6))  # then back under the rate limit
    # (1e-6 s: seconds as floats near 1.8e9 resolve 0.24 µs)
    assert outs[-1].diagnostics["mode"] == "tracking" and outs[-1].coupling_cc < SAFE


def test_a_repeated_stamp_is_dropped_and_named():
    ctrl, rest = tracking_controller()
    s, a, p = rest[0]
    run_stream(ctrl, [rest[0]])
    out = ctrl.on_measurement(s, p, None, a + DT)
    assert not out.accepted and "repeated stamp" in out.diagnostics["note"]


def test_the_rate_limit_counts_arrival_time_across_rejects():
    """Rejected samples are answered every 2 ms: the first good one after them may move the command by the rate
    limit times 2 ms, not times the stamp gap since the last accepted sample."""
    ctrl = Controller(CONFIG.replace(law_deficit_gain=0.0))
    samples = list(rig_stream(1000, t0=1.8e9))
    run_stream(ctrl, samples[:300])
    moving = ctrl.command
    assert moving - ctrl.law.state.held > 0.005  # still ramping down to the law's target
    for s, a, p in samples[300:320]:  # 20 rejected samples (a NaN spin angle), 40 ms
        out = ctrl.on_measurement(s, [p[0], p[1], p[2], math.nan, p[4]], None, a)
        assert not out.accepted and "spin_axis angle" in out.diagnostics["note"]
    assert ctrl.command == moving
    out = run_stream(ctrl, samples[320:321])[0]
    assert 0 < moving - out.coupling_cc <= CONFIG.coupling_cc_rate_max * (DT + 1e-6)


# ---- encoder faults ------------------------------------------------------------------------------------------
def with_spin_axis(samples, edit):
    """The samples with the spin-axis angle replaced by ``edit(k, angle)``."""
    for k, (s, a, p) in enumerate(samples):
        p = p.copy()
        p[3] = edit(k, p[3])
        yield s, a, p


def test_a_stuck_spin_axis_encoder_is_a_fault_within_three_samples_and_safe_until_consistent_again():
    ctrl, rest = tracking_controller()
    stuck_at = rest[0][2][3]
    outs = run_stream(ctrl, with_spin_axis(rest, lambda k, a: stuck_at if k < 500 else a))  # stuck for 1 s
    fault = next(k for k, o in enumerate(outs) if o.diagnostics["fault"])
    assert fault <= 3, fault
    assert "encoder fault on spin_axis" in outs[fault].diagnostics["note"]
    assert outs[fault].diagnostics["level"] == 2  # ERROR
    assert all(o.coupling_cc == SAFE for o in outs[fault:500])  # safe through the fault
    assert "consistent again" in " ".join(o.diagnostics["note"] for o in outs[500:])
    assert outs[-1].diagnostics["mode"] == "tracking" and not outs[-1].diagnostics["fault"]


@pytest.mark.parametrize("toggle", [False, True], ids=["frozen count", "count toggling by one"])
def test_a_stuck_encoder_stays_a_fault_while_the_coupling_has_not_followed_the_safe_command(toggle):
    """A coupling at its weakest (the driver lags the safe command, or ignores it) leaves the flywheel nearly free
    of the spin axis: its model cannot contradict a stopped spin axis, and only the encoder's own standstill
    tells the fault goes on."""
    ctrl, rest = tracking_controller()
    q = 2 * math.pi / CONFIG.counts_per_rev
    stuck_at = rest[0][2][3]
    stuck = list(with_spin_axis(rest[:1250], lambda k, a: stuck_at + (q * (k % 2) if toggle else 0.0)))  # 2.5 s
    outs = run_stream(ctrl, stuck, applied=CONFIG.coupling_cc_min)
    fault = next(k for k, o in enumerate(outs) if o.diagnostics["fault"])
    assert fault <= 3
    assert all(o.coupling_cc == SAFE for o in outs[fault:]), next(k for k, o in enumerate(outs[fault:])
                                                                 if o.coupling_cc != SAFE)
    assert "spin_axis turned" in outs[-1].diagnostics["fault_recovery"], outs[-1].diagnostics["fault_recovery"]


def test_a_single_glitch_is_left_out_without_a_fault():
    ctrl, rest = tracking_controller()
    held = ctrl.command
    outs = run_stream(ctrl, with_spin_axis(rest[:500], lambda k, a: a + 0.3 if k == 10 else a))
    assert ctrl.counters.outliers == 1 and ctrl.counters.faults == 0
    assert all(o.diagnostics["mode"] == "tracking" for o in outs)
    assert abs(outs[-1].coupling_cc - held) < 0.01


@pytest.mark.parametrize("noise, fault", [(0.05, True), (3e-4, False)], ids=["500x the noise", "3x the noise"])
def test_a_noisy_encoder_is_a_fault_and_three_times_the_configured_noise_is_not(noise, fault):
    ctrl, rest = tracking_controller()
    rng = np.random.default_rng(5)
    outs = run_stream(ctrl, with_spin_axis(rest[:1000], lambda k, a: a + noise * rng.standard_normal()))
    faulty = [k for k, o in enumerate(outs) if o.diagnostics["fault"]]
    if fault:
        assert faulty and faulty[0] < 20 and "spin_axis" in outs[faulty[0]].diagnostics["fault"]
    else:
        assert not faulty and outs[-1].diagnostics["mode"] == "tracking"


# ---- cc_applied ----------------------------------------------------------------------------------------------
def test_without_a_cc_applied_report_the_own_command_stands_in_and_the_diagnostics_say_so():
    ctrl = Controller(CONFIG)
    outs = run_stream(ctrl, rig_stream(200, t0=1.8e9), applied=None)
    assert outs[-1].diagnostics["cc_applied_source"] == "own command (not reported)"
    assert ctrl.counters.cc_applied_missing == 200


def test_a_reported_cc_applied_is_what_the_estimator_uses():
    """A clamping rig reports 0.03 while the controller commands the safe 0.052: the flywheel's model runs
    with 0.03, which gives another estimate than the own command would."""
    reported, own = Controller(CONFIG), Controller(CONFIG)
    samples = list(rig_stream(300, t0=1.8e9))
    a = run_stream(reported, samples, applied=0.03)
    b = run_stream(own, samples, applied=None)
    assert a[-1].diagnostics["cc_applied_source"] == "reported"
    assert a[-1].estimate.slip != b[-1].estimate.slip
