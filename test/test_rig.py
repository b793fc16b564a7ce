"""controller_node alone against a rig double (test/rig_double.py, a separate process): wall-clock stamps, BEST_EFFORT
at 500 Hz with jitter and 5 % drops, wrapped 4096-count encoders, the rig's own joint names in its own order,
and a script of faults, one after another on one time line. Each test judges one event from what the rig
received: the commands (finite, in range, rate-limited; the safe value when it must be), the estimates and
the controller's /diagnostics."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gyropto_ros.control import load_controller_config
from gyropto_ros.io.processes import interrupt, ros_arguments, start

pytestmark = [pytest.mark.ros, pytest.mark.slow]

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rig_double import rig_parameters  # noqa: E402

RIG = Path(__file__).resolve().parent / "rig_double.py"
CONFIG = load_controller_config()
SAFE, RATE_MAX = CONFIG.coupling_cc_safe, CONFIG.coupling_cc_rate_max
# The watchdog timeout of these runs: the test machines pause a process, or the delivery between two, for up to
# ~100 ms now and then, and the default 0.1 s would make each pause a stale event (correctly: the controller
# cannot tell a late delivery from a silent rig). The default is tested in test_controller_node.
TIMEOUT = 0.3
RATE = 500.0
PERIOD = 1.0 / RATE
EVENTS = [
    {"t": 3.0, "kind": "stuck", "duration": 1.0},
    {"t": 5.5, "kind": "glitch"},
    {"t": 7.0, "kind": "noisy", "duration": 0.5},
    {"t": 9.0, "kind": "zero_stamps", "duration": 0.6},
    {"t": 10.5, "kind": "repeated_stamps", "duration": 0.1},
    {"t": 12.0, "kind": "back"},
    {"t": 14.0, "kind": "forward"},
    {"t": 16.0, "kind": "clock_step"},
    {"t": 18.0, "kind": "silence", "duration": 3.0},
    {"t": 23.0, "kind": "nan_velocity", "duration": 0.2},
    {"t": 24.0, "kind": "missing_joint", "duration": 0.05},
    {"t": 25.0, "kind": "extra_joint", "duration": 0.2},
    {"t": 26.0, "kind": "stop_reporting"},
]
DURATION = 29.0


class Run:
    def __init__(self, data: dict):
        self.t0 = data["t0"]
        self.samples = data["samples"]  # (wall, stamp_ns or None, tag)
        self.commands = np.array(data["commands"], dtype=float).reshape(-1, 2)  # (wall, c_c)
        self.diagnostics = data["diagnostics"]  # (wall, level, message, values)
        self.estimates = data["estimates"]  # (wall, measurement stamp [ns], the command that answered it)

    def window(self, start: float, stop: float) -> np.ndarray:
        """Commands received between ``start`` and ``stop`` s of the time line."""
        t = self.commands[:, 0] - self.t0
        return self.commands[(t >= start) & (t < stop), 1]

    def stalls(self) -> list[tuple[float, float]]:
        """(start, end) on the time line of each pause of the rig's publishing long enough to make the controller
        stale, outside the scripted silence: this process stalled (a loaded machine pauses one for up to
        ~100 ms), and the safe c_c that followed was the right answer to it."""
        sent = np.array([w for w, stamp, _ in self.samples if stamp is not None]) - self.t0
        gap = np.diff(sent)
        long = np.flatnonzero(gap > TIMEOUT - 2 * PERIOD)
        return [(sent[i], sent[i + 1]) for i in long if not 18.0 - PERIOD <= sent[i] < 21.0]

    def law(self, start: float, stop: float, below: float) -> np.ndarray:
        """Commands between ``start`` and ``stop`` s, less the ramps back from the safe c_c after the rig's own
        stalls (each down to ``below`` the safe value at the rate limit) and the stalls themselves."""
        t = self.commands[:, 0] - self.t0
        keep = (t >= start) & (t < stop)
        for s0, s1 in self.stalls():
            keep &= ~((t >= s0) & (t < s1 + below / RATE_MAX + 0.05))
        return self.commands[keep, 1]

    def samples_to_safe(self, kind: str, start: float) -> int:
        """How many samples of the event ``kind`` (from ``start`` s) the rig had sent up to the measurement that
        the first safe command after ``start`` answered: a count of samples, which stalls do not change."""
        answer = next(stamp for wall, stamp, cc in self.estimates if wall - self.t0 >= start and cc == SAFE)
        return sum(1 for wall, stamp, tag in self.samples
                   if tag == kind and wall - self.t0 >= start and stamp is not None and stamp <= answer)

    def answers_to(self, kind: str, start: float, skip: int) -> list[float]:
        """The commands that answered the samples of the event ``kind`` (from ``start`` s), less the first
        ``skip`` of them."""
        answer = {stamp: cc for _, stamp, cc in self.estimates}
        tagged = [stamp for wall, stamp, tag in self.samples if tag == kind and wall - self.t0 >= start]
        return [answer[stamp] for stamp in tagged[skip:] if stamp in answer]

    def diags(self, start: float, stop: float) -> list:
        return [d for d in self.diagnostics if start <= d[0] - self.t0 < stop]

    def first_diag(self, text: str, start: float, stop: float):
        return next((d for d in self.diags(start, stop) if text in d[2]), None)


def run_rig(tmp_path, events, duration, stamp_clock="ros", controller_params=None, rate=RATE) -> Run:
    params = {**rig_parameters(), "watchdog_timeout": TIMEOUT, **(controller_params or {})}
    controller = start("controller_node", *ros_arguments(params),
                       log_dir=tmp_path)
    out = tmp_path / "rig.json"
    try:
        rig = subprocess.run([sys.executable, str(RIG), "--rate", str(rate), "--duration", str(duration),
                              "--events", json.dumps(events), "--stamp-clock", stamp_clock, "--out", str(out),
                              "--controller-pid", str(controller.pid)],
                             capture_output=True, text=True, timeout=duration + 90)
        assert rig.returncode == 0, rig.stdout[-2000:] + rig.stderr[-2000:]
    finally:
        code, _ = interrupt(controller, timeout=10.0)
    log = (tmp_path / "controller_node.log").read_text()
    assert code == 0 and "Traceback" not in log, log[-3000:]
    return Run(json.loads(out.read_text()))


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    return run_rig(tmp_path_factory.mktemp("rig"), EVENTS, DURATION)


def test_the_law_acts_on_wall_clock_stamps(rig):
    cc = rig.law(2.0, 3.0, 0.02)
    assert cc.size > 150 and np.all(cc < SAFE - 0.02), cc[:5]  # left the safe value: the law acts


def test_every_stale_event_is_the_scripted_silence_or_a_stall_of_the_rig(rig):
    """What the other tests leave out as the rig's stalls are the only stale events, besides the silence."""
    scripted = [(e["t"], e["t"] + e["duration"] + 0.2) for e in EVENTS  # no measurement, or only rejected ones
                if e["kind"] in ("silence", "zero_stamps", "repeated_stamps")] + [(DURATION, np.inf)]  # the rig ended
    stale = [d[0] - rig.t0 for d in rig.diagnostics if "stale" in d[2]]
    explained = scripted + [(s0, s1 + 0.2) for s0, s1 in rig.stalls()]
    unexplained = [round(t, 3) for t in stale if not any(s0 < t <= s1 for s0, s1 in explained)]
    assert not unexplained, (unexplained, explained)


def test_every_command_is_finite_in_range_and_rate_limited(rig):
    cc = rig.commands[:, 1]
    assert np.all(np.isfinite(cc)) and np.all((cc >= CONFIG.coupling_cc_min) & (cc <= CONFIG.coupling_cc_max))
    # The rate limit counts the controller's wall time between its commands. Seen from the rig, that time is at
    # most (this answer received) - (the previous answered measurement published): a bound that stalls of either
    # process only loosen. A jump to the safe value, or a ramp from a safe command sent in between (a watchdog
    # event, which answers no measurement), is the one exception.
    published = {}
    for wall, stamp, _ in rig.samples:
        if stamp is not None:
            published.setdefault(stamp, wall)
    violations = []
    for (_, s0, c0), (r1, _, c1) in zip(rig.estimates, rig.estimates[1:], strict=False):
        gap = min(r1 - published[s0], TIMEOUT)
        between = rig.commands[(rig.commands[:, 0] > r1 - gap - 0.5) & (rig.commands[:, 0] <= r1), 1]
        if c1 == SAFE or SAFE in between:
            continue
        if abs(c1 - c0) > RATE_MAX * gap + 1e-9:
            violations.append((round(r1 - rig.t0, 3), c0, c1, gap))
    assert not violations, violations[:5]


def test_a_stuck_encoder_is_an_error_naming_the_joint_and_the_command_is_safe_until_it_recovers(rig):
    fault = rig.first_diag("encoder fault on spin_axis", 3.0, 4.0)
    assert fault is not None and fault[1] == 2  # ERROR
    n = rig.samples_to_safe("stuck", 3.0)
    assert 3 <= n <= 5  # a few samples (the check needs 3)
    answers = rig.answers_to("stuck", 3.0, n)
    assert len(answers) > 400 and np.all(np.array(answers) == SAFE)  # every later stuck sample: the safe c_c
    assert rig.first_diag("consistent again", 4.0, 5.5) is not None
    assert np.all(rig.law(5.4, 5.5, 0.01) < SAFE - 0.01)  # the law took over again


def test_a_single_glitch_is_left_out_and_is_not_a_fault(rig):
    assert not [d for d in rig.diags(5.5, 6.5) if d[1] == 2]
    assert np.all(rig.law(5.5, 6.5, 0.01) < SAFE - 0.01)
    # /diagnostics comes once a second, stamped when the (perhaps starved) rig double takes it: windows wider
    # than the period (a 1 s window after the glitch was once empty), before the next event at 7.0 s
    before = rig.diags(3.5, 5.5)[-1][3]
    after = rig.diags(5.8, 7.0)[-1][3]
    assert int(after["outliers"]) == int(before["outliers"]) + 1 and after["faults"] == before["faults"]


def test_a_noisy_encoder_is_an_error_naming_the_joint(rig):
    fault = rig.first_diag("encoder fault on spin_axis", 7.0, 7.5)
    n = rig.samples_to_safe("noisy", 7.0)
    assert fault is not None and 3 <= n <= 50  # within 0.1 s of sampling
    answers = rig.answers_to("noisy", 7.0, n)
    assert len(answers) > 150 and np.all(np.array(answers) == SAFE)


def test_zero_stamps_are_named_and_the_command_sent_is_the_safe_one(rig):
    named = rig.first_diag("zero stamps", 9.0, 9.4)
    assert named is not None and "safe c_c 0.052 N m s" in named[2], named
    safe = rig.window(9.0 + TIMEOUT + 2 * PERIOD, 9.6)
    assert safe.size > 50 and np.all(safe == SAFE)


@pytest.mark.parametrize("start, text", [(10.5, "repeated stamp"), (12.0, "time jumped back"),
                                         (14.0, "time jumped forward"), (16.0, "clock step")])
def test_each_stamp_fault_is_named_and_the_law_comes_back(rig, start, text):
    assert rig.first_diag(text, start, start + 0.2) is not None, [d[2] for d in rig.diags(start, start + 0.2)]
    assert np.all(rig.law(start + 1.4, start + 1.5, 0.005) < SAFE - 0.005)


def test_a_silence_gives_the_safe_cc_within_the_watchdog_timeout_and_the_law_resumes(rig):
    last = max(w for w, stamp, _ in rig.samples if stamp is not None and w - rig.t0 < 18.0)
    safe = rig.commands[(rig.commands[:, 0] > last) & (rig.commands[:, 1] == SAFE)]
    assert safe.size and safe[0, 0] - last <= TIMEOUT + 0.12, safe[0, 0] - last  # a stall of ~0.1 s on top
    assert rig.first_diag("stale", 18.0, 18.0 + TIMEOUT + 0.2) is not None
    assert rig.first_diag("measurements resumed", 21.0, 21.3) is not None
    assert np.all(rig.law(22.5, 23.0, 0.01) < SAFE - 0.01)


def test_nan_velocities_an_extra_joint_and_a_missing_joint_are_handled(rig):
    assert np.all(rig.law(23.0, 23.3, 0.01) < SAFE - 0.01)  # velocities are not used
    assert rig.first_diag("flywheel angle", 24.0, 24.2) is not None  # named
    held = rig.law(24.0, 24.05, 0.01)
    assert np.all(held < SAFE - 0.01)  # held, shorter than the watchdog timeout
    assert np.all(rig.law(25.0, 25.3, 0.01) < SAFE - 0.01)


def test_a_rig_that_stops_reporting_the_applied_cc_is_supported_and_said(rig):
    values = rig.diags(27.0, 29.0)[-1][3]
    assert values["cc_applied_source"] == "own command (not reported)"
    assert np.all(rig.law(27.0, 29.0, 0.01) < SAFE - 0.01)


def test_nothing_is_lost_between_the_driver_and_the_controller(rig):
    published = {s for _, s, tag in rig.samples if s is not None and tag not in ("zero_stamps", "repeated_stamps")}
    answered = {stamp for _, stamp, _ in rig.estimates}
    lost = published - answered
    assert len(lost) <= 0.001 * len(published), f"{len(lost)} of {len(published)} measurements unanswered"


def test_steady_clock_stamps_work_as_well(tmp_path):
    run = run_rig(tmp_path, [], 6.0, stamp_clock="steady")
    cc = run.law(3.0, 6.0, 0.02)
    assert cc.size > 300 and np.all(cc < SAFE - 0.02), cc[:5]
    assert not [d for d in run.diagnostics if d[1] == 2]


def test_the_rig_double_is_a_plausible_device():
    """The double's flywheel follows the coupling: at a constant c_c its mean slip ϑ̇ − θ̇ is −c_g ϑ̇ / c_c."""
    from rig_double import CG, Device

    d = Device(seed=0, driver_gain=1.0)
    d.advance(20.0)  # the flywheel's time constant Jp / c_c is 2 s
    slips, speeds = [], []
    for _ in range(1000):
        d.advance(0.01)
        slips.append(d.fly_speed - d.spin_speed(d.t))
        speeds.append(d.fly_speed)
    assert np.mean(slips) == pytest.approx(-CG * np.mean(speeds) / SAFE, rel=0.05)
