"""The pure Controller (gyropto_ros/control/controller.py): any input → safe command, watchdog timing, time
jumps, bad input, restart from nothing, configuration."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gyropto_ros.config import ConfigError
from gyropto_ros.control import Controller, ControllerConfig, load_controller_config
from gyropto_ros.control.config import node_parameters

CONFIG = load_controller_config()
DT = 0.005


def stream(n, t0=0.0, spin=-70.0, fly=-69.0, seed=0):
    """Measurements of a steadily spinning device, quantised to the configured encoder."""
    rng = np.random.default_rng(seed)
    q = 2 * math.pi / CONFIG.counts_per_rev
    for k in range(n):
        t = t0 + k * DT
        pos = np.array([0.01, 0.02, spin * t / 22.54, spin * t, fly * t]) + 1e-4 * rng.standard_normal(5)
        yield t, np.round(pos / q) * q


def feed(ctrl, n, **kw):
    out = None
    for t, pos in stream(n, **kw):
        out = ctrl.on_measurement(t, pos, ctrl.command)
    return out


floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.05, 2.0), st.lists(floats, min_size=5, max_size=5), floats,
                          st.booleans()), min_size=1, max_size=60))
@example([(0.0, [0.0] * 5, 0.0, False), (0.0, [0.0] * 5, 0.0, False), (1.1311754976233662e-228, [0.0] * 5, 0.0, False),
          (1.1311754976233662e-228, [0.0] * 5, 0.0, False)])  # stamp gaps whose product underflows to 0
def test_any_input_sequence_gives_a_finite_bounded_rate_limited_command(seq):
    """Whatever arrives (NaN/Inf, huge angles, stamps going back or leaping, bad cc_applied, watchdog
    ticks between), the command stays finite, in [min, max], and moves by at most rate_max times the time
    since the previous command (capped at watchdog_timeout), a jump to the safe c_c aside; a rejected
    measurement is answered with the held command or the safe one."""
    c = CONFIG.replace(law_deficit_gain=5.0, law_slip_gain=5.0)
    ctrl = Controller(c)
    t = 0.0
    last_output = None  # arrival time (here the stamp) of the last command
    for dt, pos, cc, tick in seq:
        t += dt
        if tick and ctrl.on_timer(t + 0.5 * c.watchdog_timeout) is not None:
            last_output = t + 0.5 * c.watchdog_timeout
        before = ctrl.command
        out = ctrl.on_measurement(t, pos, cc)
        assert math.isfinite(out.coupling_cc)
        assert c.coupling_cc_min <= out.coupling_cc <= c.coupling_cc_max
        if out.coupling_cc != c.coupling_cc_safe:  # the jump to the safe value is the one exception
            allowance = 0.0 if last_output is None else min(max(t - last_output, 0.0), c.watchdog_timeout)
            assert abs(out.coupling_cc - before) <= c.coupling_cc_rate_max * allowance + 1e-12
        if not out.accepted:
            assert out.coupling_cc in (before, c.coupling_cc_safe)
        last_output = t


def test_watchdog_commands_safe_cc_after_timeout_exact_to_one_sample():
    c = CONFIG.replace(coupling_cc_nominal=0.1, law_deficit_gain=0.0, law_speed_exponent=0.0, coupling_cc_rate_max=1.0)
    ctrl = Controller(c)
    feed(ctrl, 400)
    last = 399 * DT
    assert ctrl.command == pytest.approx(0.1, abs=c.law_deadband + 1e-9)
    fired = []
    for k in range(1, 200):
        now = last + k * DT
        out = ctrl.on_timer(now)
        if out is not None:
            fired.append(now)
            assert out.coupling_cc == c.coupling_cc_safe
            assert out.diagnostics["watchdog"] == "stale"
    assert len(fired) == 1, "the watchdog fires once per stale period"
    assert last + c.watchdog_timeout - 1e-9 < fired[0] <= last + c.watchdog_timeout + DT + 1e-9
    assert ctrl.watchdog.stale_events == 1
    fresh = Controller(c)
    feed(fresh, 400)
    assert fresh.on_timer(last + c.watchdog_timeout - 1e-6) is None  # one sample early: still fine
    assert fresh.on_timer(last + c.watchdog_timeout + 1e-6) is not None


def test_measurements_resuming_after_stale_ramp_from_the_safe_cc():
    c = CONFIG.replace(coupling_cc_nominal=0.1, law_deficit_gain=0.0, law_speed_exponent=0.0,
                       law_margin_exponent=0.0)  # target = nominal
    ctrl = Controller(c)
    out = feed(ctrl, 4000)  # 20 s: the rate limit has brought the command to nominal
    assert out.coupling_cc == pytest.approx(0.1, abs=c.law_deadband + 1e-9)
    ctrl.on_timer(20.0 + c.watchdog_timeout + 0.05)
    assert ctrl.command == c.coupling_cc_safe
    gap_end = 20.0 + 0.5  # gap shorter than time_jump_forward: estimator predicts through it
    outs = [ctrl.on_measurement(t, p, ctrl.command) for t, p in stream(200, t0=gap_end)]
    assert outs[0].diagnostics["note"] == "measurements resumed"
    cmds = np.array([c.coupling_cc_safe] + [o.coupling_cc for o in outs])
    assert np.all(np.abs(np.diff(cmds)) <= c.coupling_cc_rate_max * c.watchdog_timeout + 1e-12)
    assert np.all(np.abs(np.diff(cmds[1:])) <= c.coupling_cc_rate_max * DT + 1e-12)
    assert cmds[-1] > cmds[1]


@pytest.mark.parametrize("jump, resets", [(-1.0, 1), (CONFIG.time_jump_forward + 0.5, 1),
                                          (0.5 * CONFIG.time_jump_forward, 0)])
def test_time_jumps_reinitialise_the_estimator_and_small_gaps_do_not(jump, resets):
    ctrl = Controller(CONFIG)
    feed(ctrl, 400)
    assert abs(ctrl.estimator.estimate().spin_axis_speed + 70.0) < 0.5
    t_next = 399 * DT + jump
    out = feed(ctrl, 1, t0=t_next)
    assert ctrl.counters.resets == resets
    if resets:
        assert "time jumped" in ctrl.last_reset_reason
        assert out.estimate.spin_axis_speed == 0.0  # re-initialised: speeds unknown again
        assert out.estimate.spin_axis_speed_variance == pytest.approx(CONFIG.initial_speed_std ** 2, rel=1e-3)
    # either way it (re)converges
    out = feed(ctrl, 400, t0=t_next + DT)
    assert abs(out.estimate.spin_axis_speed + 70.0) < 0.5


def test_restart_from_nothing_converges_within_one_second():
    """A fresh controller joining a running device mid-stream: slip within 0.1 rad/s of truth in 1 s."""
    ctrl = Controller(CONFIG)
    out = feed(ctrl, 200, t0=1234.5)
    assert out.estimate.slip == pytest.approx(1.0, abs=0.1)
    assert out.estimate.slip_std < 0.1


def test_nan_measurement_is_rejected_counted_and_the_command_held():
    ctrl = Controller(CONFIG)
    feed(ctrl, 100)
    before = ctrl.command
    for bad in ([math.nan] * 5, [0, 0, 0, math.inf, 0], [0, 0, 0, 1e12, 0], [1.0, 2.0]):
        out = ctrl.on_measurement(100 * DT, bad, 0.05)
        assert not out.accepted and out.coupling_cc == before
    assert ctrl.counters.rejected_measurements == 4
    out = ctrl.on_measurement(math.nan, [0.0] * 5, 0.05)
    assert ctrl.counters.rejected_measurements == 5
    ctrl.on_measurement(101 * DT, next(stream(102))[1], math.nan)
    assert ctrl.counters.rejected_cc_applied == 1


def test_config_file_and_dataclass_hold_the_same_keys():
    params = node_parameters()
    assert set(ControllerConfig.keys()) <= set(params)


@pytest.mark.parametrize("key, value, match", [
    ("coupling_cc_max", 0.001, r"coupling_cc_max = 0.001 in config/controller.yaml: must be > coupling_cc_min"),
    ("watchdog_timeout", -1.0, r"watchdog_timeout = -1.0 in config/controller.yaml: must be > 0"),
    ("coupling_cc_safe", 5.0, r"coupling_cc_safe = 5.0 in config/controller.yaml: must be <= 0.2"),
    ("law_deficit_gain", float("nan"), r"law_deficit_gain = nan in config/controller.yaml: must be finite"),
])
def test_bad_values_are_config_errors_naming_file_key_value_and_range(key, value, match):
    with pytest.raises(ConfigError, match=match):
        CONFIG.replace(**{key: value})


@pytest.mark.parametrize("fit", ["reader", "reader_driver", "reader_driver_warned"])
def test_the_reader_s_float_fits_without_the_reader_are_a_config_error(fit):
    assert CONFIG.replace(law_identify_float_fit=fit).law_identify_float_fit == fit
    with pytest.raises(ConfigError, match=rf"law_identify_float_fit = {fit} in config/controller.yaml: needs the "
                                          r"driver-gain reader \(law_driver_gain_span > 0, not 0\)"):
        CONFIG.replace(law_identify_float_fit=fit, law_driver_gain_span=0)
    CONFIG.replace(law_identify_float_fit="joint_driver_warned", law_driver_gain_span=0)  # the control's pair reads


def test_unknown_key_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown parameter.*coupling_cc_maxx"):
        ControllerConfig.from_mapping({**node_parameters(), "coupling_cc_maxx": 1.0})


def test_reconfigure_keeps_the_estimate_and_reclamps_the_command():
    ctrl = Controller(CONFIG)
    feed(ctrl, 400)
    speed = ctrl.estimator.estimate().spin_axis_speed
    ctrl.reconfigure(CONFIG.replace(coupling_cc_min=0.06, coupling_cc_safe=0.06, coupling_cc_nominal=0.06))
    assert ctrl.command == 0.06
    assert ctrl.estimator.estimate().spin_axis_speed == speed
