"""Closed loop: wave_node, sim_node and controller_node as separate processes resolved through the
ament index, with the parameters of config/, in lockstep sim time, recorded by bag_record; judged from
outside the nodes (the bag, /diagnostics, exit codes).

Tolerances: ring mean speed within 2 % of ω0 over [60, 90] s; slip estimate RMSE against sim/truth
≤ 0.1 rad/s (the estimator's documented accuracy is ~0.03 rad/s at 4096 counts/rev; the slip itself is
~1 rad/s); determinism is exact (bit-identical commands).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from gyropto_ros.io import bags, contract
from gyropto_ros.io.closed_loop import ClosedLoop
from gyropto_ros.io.convert import set_stamp, stamp_seconds
from gyropto_ros.io.processes import wait_until
from gyropto_ros.jobs.analyze import record_from_bag

pytestmark = [pytest.mark.ros, pytest.mark.slow]

OMEGA0 = np.pi  # the harmonic preset: T = 2 s
T = {k: contract.absolute(v) for k, v in {
    "truth": contract.SIM_TRUTH, "command": contract.CC_COMMAND,
    "estimate": contract.CONTROLLER_ESTIMATE, "wave": contract.WAVE_ELEVATION,
    "joints": contract.JOINT_STATES}.items()}
T["diagnostics"] = contract.DIAGNOSTICS


def _stamp(msg) -> float:
    return stamp_seconds(msg.header.stamp)


def _diag_values(bag, node="sim_node"):
    """The last DiagnosticStatus values (dict) of ``node`` in the bag."""
    last = {}
    for _, msg in bags.read_topics(bag, [T["diagnostics"]]).get(T["diagnostics"], []):
        for s in msg.status:
            if s.name.rsplit("/", 1)[-1] == node:  # the status name is the node's fully qualified name
                last = {kv.key: kv.value for kv in s.values}
    return last


HARMONIC_SECONDS = 60.0


def _run(out, duration, preset="harmonic_seed", **kw):
    loop = ClosedLoop(out, preset, duration=duration, **kw)
    return loop


@pytest.fixture(scope="module")
def harmonic(tmp_path_factory):
    """60 s of the harmonic preset, closed loop; every node stopped with SIGINT at the end."""
    out = tmp_path_factory.mktemp("harmonic")
    with _run(out, HARMONIC_SECONDS) as loop:
        loop.start()
        wall0 = time.monotonic()
        code = loop.wait_sim_exit(wall_timeout=600.0)
        wall = time.monotonic() - wall0
        stops = loop.stop()
    msgs = bags.read_topics(loop.bag, list(T.values()))
    return {"bag": loop.bag, "code": code, "stops": stops, "msgs": msgs, "wall": wall, "loop": loop}


def test_harmonic_closed_loop_synchronises_and_stays(harmonic):
    assert harmonic["code"] == 0, harmonic["loop"].log("sim_node").read_text()[-3000:]
    truth = harmonic["msgs"][T["truth"]]
    t = np.array([_stamp(m) for _, m in truth])
    ring = np.array([m.velocity[contract.JOINT_NAMES.index(contract.RING)] for _, m in truth])
    assert t[-1] == pytest.approx(HARMONIC_SECONDS, abs=0.01)
    late = t >= HARMONIC_SECONDS - 20.0  # mean ring speed within 1 % of ω0 in every 5 s window from 15 s on
    assert abs(np.mean(np.abs(ring[late])) - OMEGA0) <= 0.02 * OMEGA0
    from gyropto_ros import metrics

    assert metrics.loss_of_sync_time(t, ring, OMEGA0) is None


def test_every_node_exits_cleanly_on_sigint_and_the_bag_is_complete(harmonic):
    for name, (code, seconds) in harmonic["stops"].items():
        assert code == 0, f"{name}: exit {code}"
        assert seconds < 5.0, f"{name}: {seconds:.1f} s to exit"
    info = bags.bag_info(harmonic["bag"])
    counts = {name: topic.count for name, topic in info.topics.items()}
    # one sim/truth sample per control period (200 Hz) and the initial one
    assert counts[T["truth"]] == round(HARMONIC_SECONDS * 200) + 1


def test_the_applied_cc_reported_with_each_measurement_is_the_controllers_previous_command(harmonic):
    commands = [m.data for _, m in harmonic["msgs"][T["command"]]]
    coupling = len(contract.JOINT_NAMES)  # the coupling entry follows the five joints
    applied = [m.effort[coupling] for _, m in harmonic["msgs"][T["joints"]]]
    # the controller answers each measurement exactly once; the sim applies the answer over the next period and
    # reports it with the measurement that ends that period
    assert len(commands) >= len(applied) - 2
    assert applied[1:len(commands) + 1] == pytest.approx(commands[:len(applied) - 1], abs=0.0)


def test_slip_estimate_tracks_the_true_slip(harmonic):
    record = record_from_bag(harmonic["bag"], omega0=OMEGA0)
    assert record.slip_estimate is not None and record.slip_true is not None
    keep = record.t >= 5.0  # after the estimator's start-up
    err = record.slip_estimate[keep] - record.slip_true[keep]
    rmse = float(np.sqrt(np.mean(err ** 2)))
    assert rmse <= 0.1, rmse
    assert np.std(record.slip_true[keep]) > 0  # a real signal, not two zeros


def test_a_repeat_run_gives_identical_commands(harmonic, tmp_path):
    with _run(tmp_path, 10.0) as loop:
        loop.start()
        assert loop.wait_sim_exit(wall_timeout=300.0) == 0
        loop.stop()
    answers = 10 * 200 + 1  # one per measurement; after them the safe c_c of the controller's exit
    again = [m.data for _, m in bags.read_topics(loop.bag, [T["command"]])[T["command"]]]
    first = [m.data for _, m in harmonic["msgs"][T["command"]]]
    assert len(again) >= answers - 2 and again[-1] == pytest.approx(0.052)
    again = again[:min(answers, len(again) - 1)]
    assert again == first[:len(again)]  # bit for bit


def test_controller_killed_and_restarted_mid_run(tmp_path):
    """The sim runs on its timeout policy through the gap; the restarted controller resumes; the gap shows
    on /diagnostics as command timeouts; nothing crashes."""
    # The sim keeps waiting command_timeout per period through the gap (no free run, which would outrun the
    # ~2 s restart and end the run first): the restarted controller finds it still running.
    with _run(tmp_path, 16.0, overrides={"sim_node": {"command_timeouts_before_free_run": 100000}}) as loop:
        loop.start()
        assert loop.wait_sim_time(5.0, wall_timeout=120.0)
        loop.kill_node("controller_node")
        killed_at, killed_wall = loop.sim_time, time.time_ns()
        assert loop.wait_sim_time(killed_at + 0.02, wall_timeout=60.0), "the sim stopped without its controller"
        loop.start_node("controller_node")
        restarted_wall = time.time_ns()
        assert loop.wait_sim_exit(wall_timeout=300.0) == 0
        stops = loop.stop()
    assert all(code == 0 for code, _ in stops.values()), stops
    commands = bags.read_topics(loop.bag, [T["command"]])
    diag = _diag_values(loop.bag)
    assert int(diag["command_timeouts"]) >= 1
    # commands came before the kill and again after the restart (bag stamps: the recorder's wall clock)
    stamps = np.array([s for s, _ in commands[T["command"]]])
    assert np.any(stamps < killed_wall) and np.any(stamps > restarted_wall)
    assert not np.any((stamps > killed_wall + 100_000_000) & (stamps < restarted_wall))


def test_nan_burst_on_the_wave_stream_is_rejected_and_the_run_continues(tmp_path):
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.duration import Duration
    from rclpy.node import Node

    # The injector exists before the loop starts, so the sim and the recorder have matched it by the time the
    # NaNs are due (discovery of a late participant can take seconds, in which lockstep runs on for many).
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = Node("nan_injector", namespace=contract.NAMESPACE, context=context)
        pub = node.create_publisher(PointStamped, contract.WAVE_ELEVATION, contract.WAVE_STREAM)
        with _run(tmp_path, 14.0) as loop:
            loop.start()
            # the sim and the recorder subscribe: wait until both matched (the recorder alone would ack too)
            assert wait_until(lambda: pub.get_subscription_count() >= 2, 20.0), pub.get_subscription_count()
            assert loop.wait_sim_time(4.0, wall_timeout=120.0)
            now = loop.sim_time  # just sampled: the NaNs are due 3 s of sim time from here, within the preview
            for k in range(20):  # stamps on the wave grid
                msg = PointStamped()
                t_ns = int(round((now + 3.0 + k / 50.0) * 50)) * 20_000_000
                set_stamp(msg.header.stamp, t_ns)
                msg.point.z = float("nan")
                pub.publish(msg)
            assert pub.wait_for_all_acked(Duration(seconds=10.0)), "the sim never took the NaN samples"
            assert loop.wait_sim_exit(wall_timeout=300.0) == 0
            loop.stop()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    diag = _diag_values(loop.bag)
    assert int(diag["wave_rejected_non_finite"]) == 20
    truth = bags.read_topics(loop.bag, [T["truth"]])[T["truth"]]
    assert _stamp(truth[-1][1]) == pytest.approx(14.0, abs=0.01)
    joints = len(contract.JOINT_NAMES)  # the coupling entry's velocity is NaN by design
    assert all(np.all(np.isfinite(m.velocity[:joints])) for _, m in truth)


def test_controller_absent_at_start_then_joining(tmp_path):
    """Without a controller the sim waits `command_timeout` per period for a few periods, then runs free at
    its initial c_c (the documented policy); a controller that starts later takes over."""
    nodes = ("bag_record", "sim_node", "wave_node")
    with _run(tmp_path, 25.0, nodes=nodes) as loop:
        loop.start()
        assert loop.wait_sim_time(3.0, wall_timeout=60.0), "the sim did not run on without a controller"
        joined = time.time_ns()
        loop.start_node("controller_node")
        assert loop.wait_sim_exit(wall_timeout=300.0) == 0
        stops = loop.stop()
    assert all(code == 0 for code, _ in stops.values()), stops
    msgs = bags.read_topics(loop.bag, [T["command"]])
    stamps = np.array([s for s, _ in msgs[T["command"]]])
    assert stamps.size > 0 and stamps.min() >= joined
    diag = _diag_values(loop.bag)
    assert int(diag["command_timeouts"]) >= 1
    assert diag["free_running"] in ("False", "false", "0")
