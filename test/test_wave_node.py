"""wave_node as a process: under use_sim_time the stream it publishes is the pure sea at the stamps, leads
/clock by the preview horizon, restarts when time goes back; bad parameters stop it with exit code 2."""

import json
import math
import time

import numpy as np
import pytest

from gyropto_ros.io import contract
from gyropto_ros.io.convert import set_stamp, stamp_nanoseconds
from gyropto_ros.io.processes import interrupt, start, wait_until
from gyropto_ros.waves import MeasuredRecord, load_sea_state

pytestmark = pytest.mark.ros

RATE = 50.0
HORIZON = 2.0


class Probe:
    """A test node in its own context: collects wave/elevation, the description and diagnostics, and
    publishes /clock."""

    def __init__(self, context):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        self.node = Node("wave_probe", context=context)
        self.samples: list[tuple[int, float, str]] = []
        self.descriptions: list[dict] = []
        self.diagnostics: list[str] = []
        self.node.create_subscription(PointStamped, contract.absolute(contract.WAVE_ELEVATION), self._on_sample,
                                      contract.WAVE_STREAM)
        self.node.create_subscription(String, contract.absolute(contract.WAVE_DESCRIPTION),
                                      lambda m: self.descriptions.append(json.loads(m.data)), contract.LATCHED)
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics,
                                      contract.DIAGNOSTICS_QOS)
        self.clock_pub = self.node.create_publisher(Clock, contract.CLOCK, contract.CLOCK_QOS)
        self._clock_type = Clock
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def _on_sample(self, msg):
        self.samples.append((stamp_nanoseconds(msg.header.stamp), msg.point.z, msg.header.frame_id))

    def _on_diagnostics(self, msg):
        self.diagnostics += [s.message for s in msg.status if s.name.rsplit("/", 1)[-1] == "wave_node"]

    def publish_clock(self, t_ns: int):
        msg = self._clock_type()
        set_stamp(msg.clock, t_ns)
        self.clock_pub.publish(msg)

    def spin_until(self, condition, timeout=20.0, proc=None):
        return wait_until(condition, timeout, self.executor, proc)

    def drain(self):
        """Take every message already delivered (spin_once takes one callback at a time)."""
        quiet = 0
        while quiet < 5:
            n = len(self.samples)
            self.executor.spin_once(timeout_sec=0.0)
            quiet = quiet + 1 if len(self.samples) == n else 0

    def close(self):
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()


# config/wave.yaml waits for a subscriber named sim_node; these tests' probe is any subscriber
ANY_SUBSCRIBER = ("-p", "wait_for_node:=''")

def expected_count(clock_s):
    """Samples with stamp ≤ clock + horizon on the 50 Hz grid from 0."""
    return math.floor(round((clock_s + HORIZON) * RATE, 9)) + 1


def _log(tmp_path, name="wave_node"):
    p = tmp_path / f"{name}.log"
    return p.read_text(errors="replace") if p.exists() else ""


def test_sim_time_stream_is_the_pure_sea_at_the_stamps_and_leads_clock_by_the_horizon(ros_context, tmp_path):
    probe = Probe(ros_context)
    proc = start("wave_node", "--ros-args", *ANY_SUBSCRIBER, "-p", "preset:=jonswap_default",
                 "-p", f"sample_rate:={RATE}", "-p", f"preview_horizon:={HORIZON}", log_dir=tmp_path)
    try:
        # before any /clock: the stream up to start (0) + horizon
        assert probe.spin_until(lambda: len(probe.samples) >= expected_count(0.0), proc=proc), _log(tmp_path)
        probe.spin_until(lambda: False, timeout=0.2)  # nothing more may come without a clock
        assert len(probe.samples) == expected_count(0.0)
        lead_checks = []
        for i in range(1, 121):  # a 200 Hz clock over 0.6 s
            clock_ns = i * 5_000_000
            probe.publish_clock(clock_ns)
            want = expected_count(clock_ns * 1e-9)
            assert probe.spin_until(lambda w=want: len(probe.samples) >= w, timeout=5.0), _log(tmp_path)
            max_stamp = max(s for s, _, _ in probe.samples)
            lead_checks.append((max_stamp - clock_ns) * 1e-9)
        leads = np.array(lead_checks)
        assert np.all(leads <= HORIZON + 1e-9) and np.all(leads >= HORIZON - 1 / RATE - 1e-9)

        stamps = np.array([s for s, _, _ in probe.samples], dtype=np.int64)
        eta = np.array([z for _, z, _ in probe.samples])
        np.testing.assert_array_equal(stamps, np.arange(stamps.size, dtype=np.int64) * 20_000_000)
        sea = load_sea_state("jonswap_default")
        assert np.max(np.abs(eta - sea.elevation(stamps * 1e-9))) <= 1e-12
        assert {f for _, _, f in probe.samples} == {"float_reference"}

        assert probe.spin_until(lambda: probe.descriptions, timeout=5.0)
        d = probe.descriptions[-1]
        assert d["name"] == "jonswap_default" and d["seed"] == sea.info["seed"] and d["n_components"] == 256
        assert d["sample_rate"] == RATE and d["preview_horizon"] == HORIZON

        # time goes back (a sim reset): the stream restarts at the new time and says so
        n_before = len(probe.samples)
        probe.publish_clock(200_000_000)
        assert probe.spin_until(lambda: len(probe.samples) >= n_before + expected_count(0.2) - 10, timeout=5.0)
        restarted = [s for s, _, _ in probe.samples[n_before:]]
        assert restarted == list(range(200_000_000, 2_200_000_001, 20_000_000))
        assert probe.spin_until(lambda: any("jumped back" in m for m in probe.diagnostics), timeout=5.0)

        # the same /clock again (the simulator waiting for its first sample): the window is re-sent
        n_before = len(probe.samples)
        probe.publish_clock(200_000_000)
        assert probe.spin_until(lambda: len(probe.samples) >= n_before + expected_count(0.2) - 10, timeout=5.0)
        resent = [s for s, _, _ in probe.samples[n_before:]]
        assert resent == list(range(200_000_000, 2_200_000_001, 20_000_000))
        assert probe.spin_until(lambda: any("re-sent" in m for m in probe.diagnostics), timeout=5.0)
        code, _ = interrupt(proc)
        assert code == 0, _log(tmp_path)
    finally:
        if proc.poll() is None:
            proc.kill()
        probe.close()


def test_stream_waits_for_the_named_consumer_not_for_the_first_subscriber(ros_context, tmp_path):
    from geometry_msgs.msg import PointStamped
    from rclpy.node import Node

    probe = Probe(ros_context)  # node "wave_probe": a recorder that comes first
    proc = start("wave_node", "--ros-args", "-p", "wait_for_node:=late_sim",
                 "-p", f"preview_horizon:={HORIZON}", log_dir=tmp_path)
    late = None
    try:
        assert probe.spin_until(lambda: any("including late_sim" in m for m in probe.diagnostics), timeout=20.0,
                                proc=proc), _log(tmp_path)
        assert probe.samples == []
        late = Node("late_sim", context=ros_context)
        got = []
        late.create_subscription(PointStamped, contract.absolute(contract.WAVE_ELEVATION), got.append,
                                 contract.WAVE_STREAM)
        probe.executor.add_node(late)
        assert probe.spin_until(lambda: len(got) >= expected_count(0.0) and len(probe.samples) >= len(got),
                                timeout=10.0), _log(tmp_path)
        assert got[0].header.stamp.sec == 0 and got[0].header.stamp.nanosec == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        if late is not None:
            probe.executor.remove_node(late)
            late.destroy_node()
        probe.close()


def test_measured_record_is_streamed_at_its_interpolated_values(ros_context, tmp_path):
    t = np.arange(0.0, 4.0 + 1e-9, 0.01) + 0.003
    eta = 0.1 * np.cos(np.pi * t) + 0.02 * np.sin(3.3 * t)
    csv = tmp_path / "probe.csv"
    csv.write_text("t,eta\n" + "\n".join(f"{a!r},{b!r}" for a, b in zip(t.tolist(), eta.tolist(), strict=True)))
    record = MeasuredRecord.from_csv(csv, RATE)
    probe = Probe(ros_context)
    proc = start("wave_node", "--ros-args", *ANY_SUBSCRIBER, "-p", f"record_csv:={csv}",
                 "-p", f"preview_horizon:={HORIZON}", log_dir=tmp_path)
    try:
        assert probe.spin_until(lambda: len(probe.samples) >= 100, proc=proc), _log(tmp_path)
        for clock_ns in range(500_000_000, 3 * 10**9 + 1, 500_000_000):  # to the record's end − horizon
            probe.publish_clock(clock_ns)
        assert probe.spin_until(lambda: any("record ended" in m for m in probe.diagnostics), timeout=5.0)
        assert probe.spin_until(lambda: len(probe.samples) >= record.time.size, timeout=5.0)
        probe.publish_clock(3 * 10**9 + 5_000_000)
        probe.spin_until(lambda: False, timeout=0.2)  # nothing after the end
        stamps = np.array([s for s, _, _ in probe.samples], dtype=np.int64)
        np.testing.assert_array_equal(stamps * 1e-9, np.round(record.time * 1e9) * 1e-9)
        values = np.array([z for _, z, _ in probe.samples])
        assert np.max(np.abs(values - record.elevation(stamps * 1e-9))) <= 1e-12
    finally:
        if proc.poll() is None:
            proc.kill()
        probe.close()


@pytest.mark.parametrize("parameter, value, words", [
    ("sample_rate", "-1.0", ["sample_rate = -1.0", "> 0"]),
    ("preview_horizon", "-2.0", ["preview_horizon = -2.0", ">= 0"]),
    ("preview_horizon", "100.0", ["preview_horizon = 100.0", "queue depth"]),
    ("preset", "nope", ["preset = 'nope'", "known presets are"]),
    ("record_csv", "/nonexistent/probe.csv", ["record_csv", "cannot read"]),
    ("sample_rate", "50", ["sample_rate"]),  # an integer where a double is declared
])
def test_bad_parameters_stop_the_node_with_exit_code_2_naming_the_parameter(parameter, value, words, tmp_path):
    proc = start("wave_node", "--ros-args", "-p", f"{parameter}:={value}", log_dir=tmp_path)
    try:
        code = proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    log = _log(tmp_path)
    assert code == 2, log
    for word in words:
        assert word in log


def test_wall_clock_stream_leads_the_wall_clock_by_the_horizon(ros_context, tmp_path):
    probe = Probe(ros_context)
    proc = start("wave_node", "--ros-args", *ANY_SUBSCRIBER, "-p", "clock:=wall", "-p", "preset:=two_harmonic",
                 "-p", "preview_horizon:=1.0",
                 log_dir=tmp_path)
    try:
        def lead():
            return (max(s for s, _, _ in probe.samples) - time.time_ns()) * 1e-9

        # the first tick sends everything from the sea's origin (up to a second before start-up, on a whole
        # second) to the horizon: a burst of up to 100 samples, whose first 50 lead by less than the horizon
        assert probe.spin_until(lambda: len(probe.samples) >= 50 and probe.descriptions and lead() >= 0.88,
                                proc=proc), _log(tmp_path)
        leads = []
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            probe.executor.spin_once(timeout_sec=0.01)
            probe.drain()
            leads.append(lead())
        leads = np.array(leads)
        # the 20 ms tick and DDS delivery (a few ms) sit between the node's clock reading and ours
        assert np.all(leads <= 1.0 + 0.005) and np.all(leads >= 1.0 - 0.02 - 0.1), (leads.min(), leads.max())
        origin = probe.descriptions[-1]["time_origin"]
        stamps = np.array([s for s, _, _ in probe.samples], dtype=np.int64)
        assert np.all(np.diff(stamps) == 20_000_000)
        sea = load_sea_state("two_harmonic")
        eta = np.array([z for _, z, _ in probe.samples])
        sea_time = (stamps - round(origin * 1e9)) * 1e-9
        assert np.max(np.abs(eta - sea.elevation(sea_time))) <= 1e-12
    finally:
        if proc.poll() is None:
            proc.kill()
        probe.close()
