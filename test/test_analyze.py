"""gyropto analyze: a contract bag becomes the run record, summary and plots; a bag that lacks topics or
is broken is a one-line error."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gyropto_ros import cli

RATE = 200.0  # Hz
N = 4000  # 20 s of sim time
SPEEDUP = 5.0  # lockstep: the bag's receive stamps run 5× faster than the sim's header stamps
WALL0 = 1_800_000_000_000_000_000  # ns
SIM0 = 100.0  # s: the sim's clock at the first sample
W0 = 2 * math.pi / 3.0


def contract_bag(path, skip=(), n=N, jump_at=None, report_applied=True):
    """A bag as the sim, controller and wave node would leave it. Per period k (sim time SIM0 + k/RATE):
    ring ψ̇ = ω0, flywheel ϑ̇ = 40 + 0.01 k (measured: +0.5 noise offset), spin axis 38; power = k W;
    cc_command = 0.001 k; applied c_c (joint_states' coupling entry) = min(cmd, 2.0); estimate slip = true
    slip + 0.05."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    from gyropto_ros.io import bags, contract

    a = contract.absolute
    w = bags.BagWriter(path)
    types = {contract.JOINT_STATES: "sensor_msgs/msg/JointState", contract.SIM_TRUTH: "sensor_msgs/msg/JointState",
             contract.GENERATOR_POWER: "std_msgs/msg/Float64", contract.CC_COMMAND: "std_msgs/msg/Float64",
             contract.CONTROLLER_ESTIMATE: "sensor_msgs/msg/JointState",
             contract.WAVE_DESCRIPTION: "std_msgs/msg/String"}
    for topic, msgtype in types.items():
        if topic not in skip:
            w.add_topic(a(topic), msgtype, [contract.MEASUREMENT_PUBLISH])

    def put(topic, stamp, msg):
        if topic not in skip:
            w.write(a(topic), stamp, serialize_message(msg))

    put(contract.WAVE_DESCRIPTION, WALL0, String(data=json.dumps({"name": "regular", "peak_frequency": W0})))
    for k in range(n):
        sim_t = SIM0 + k / RATE
        if jump_at is not None and k >= jump_at:
            sim_t -= 5.0  # a sim reset: time runs back 5 s
        wall = WALL0 + int(k / RATE / SPEEDUP * 1e9) + 1000
        sec, nsec = int(sim_t), int(round((sim_t - int(sim_t)) * 1e9))
        fly = 40.0 + 0.01 * k
        truth = JointState(name=list(contract.JOINT_NAMES), position=[0.0] * 5,
                           velocity=[0.0, 0.0, W0, 38.0, fly], effort=[0.0] * 5)
        measured = JointState(name=[*contract.JOINT_NAMES, contract.COUPLING], position=[0.0] * 5 + [math.nan],
                              velocity=[0.0, 0.0, W0, 38.0, fly + 0.5, math.nan],
                              effort=[0.0] * 5 + [min(0.001 * k, 2.0)])
        if not report_applied:
            measured = JointState(name=list(contract.JOINT_NAMES), position=[0.0] * 5,
                                  velocity=[0.0, 0.0, W0, 38.0, fly + 0.5], effort=[0.0] * 5)
        for m in (truth, measured):
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        est = JointState(name=[contract.SPIN_AXIS, contract.FLYWHEEL, "slip"], velocity=[38.0, fly, fly - 38.0 + 0.05],
                         effort=[0.01, 0.01, 0.02])
        est.header.stamp = measured.header.stamp
        put(contract.SIM_TRUTH, wall, truth)
        put(contract.JOINT_STATES, wall + 10_000, measured)
        put(contract.GENERATOR_POWER, wall + 20_000, Float64(data=float(k)))
        put(contract.CONTROLLER_ESTIMATE, wall + 200_000, est)
        put(contract.CC_COMMAND, wall + 210_000, Float64(data=0.001 * k))
    w.close()
    return path


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return contract_bag(tmp_path_factory.mktemp("analyze") / "bag")


def test_record_puts_every_topic_on_the_sim_time_base(bag):
    from gyropto_ros.jobs.analyze import record_from_bag

    r = record_from_bag(bag)
    k = np.arange(N)
    np.testing.assert_allclose(r.t, k / RATE, atol=2e-9)  # header time, from 0, not the 5× faster wall time
    np.testing.assert_allclose(r.generator_power, k, atol=0)  # sample k's power lands on sample k
    np.testing.assert_allclose(r.cc_command, 0.001 * k, atol=1e-12)
    np.testing.assert_allclose(r.cc_applied, np.minimum(0.001 * k, 2.0), atol=1e-12)
    np.testing.assert_allclose(r.flywheel_speed, 40.0 + 0.01 * k, atol=1e-12)  # the truth, not the noisy 0.5
    np.testing.assert_allclose(r.slip_true, 2.0 + 0.01 * k, atol=1e-12)
    np.testing.assert_allclose(r.slip_estimate - r.slip_true, 0.05, atol=1e-9)
    assert r.omega0 == pytest.approx(W0, rel=1e-12)


def test_measured_speeds_are_used_when_there_is_no_truth(tmp_path):
    from gyropto_ros.io import contract
    from gyropto_ros.jobs.analyze import record_from_bag

    r = record_from_bag(contract_bag(tmp_path / "bag", skip=(contract.SIM_TRUTH,), n=400))
    np.testing.assert_allclose(r.flywheel_speed, 40.5 + 0.01 * np.arange(400), atol=1e-12)
    assert r.slip_true is None and r.slip_estimate is not None


def test_without_the_coupling_entry_the_command_stands_in_for_the_applied_cc(tmp_path):
    """A rig that does not report the applied c_c (no coupling entry in joint_states, no sim/truth)."""
    from gyropto_ros.io import contract
    from gyropto_ros.jobs.analyze import record_from_bag

    path = contract_bag(tmp_path / "bag", skip=(contract.SIM_TRUTH,), n=400, report_applied=False)
    r = record_from_bag(path)
    np.testing.assert_array_equal(r.cc_applied, r.cc_command)
    assert "the command stands in" in r.source


def test_time_jump_keeps_the_samples_that_move_time_forward(tmp_path):
    from gyropto_ros.jobs.analyze import record_from_bag

    r = record_from_bag(contract_bag(tmp_path / "bag", n=2000, jump_at=1500))
    # after the reset at k = 1500 time is 5 s behind: k = 1500..1999 never pass the old maximum
    assert r.t.size == 1500
    assert np.all(np.diff(r.t) > 0)


def test_analyze_prints_the_summary_and_writes_plots_and_json(bag, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["analyze", str(bag), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "mean generator power [W]" in text and "sync retention" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mean_power"] == pytest.approx((N - 1) / 2, rel=1e-3)
    assert summary["sync_retention"] == pytest.approx(1.0)
    assert summary["slip_rmse"] == pytest.approx(0.05, rel=1e-6)
    assert summary["cc_clamped_fraction"] == pytest.approx((N - 2001) / N, abs=2 / N)
    assert {p.name for p in out.glob("*.png")} == {"speeds.png", "power.png", "coupling_cc.png", "slip.png"}


def test_missing_contract_topics_are_named_in_one_line(tmp_path, capsys):
    from gyropto_ros.io import contract

    bag = contract_bag(tmp_path / "bag", skip=(contract.GENERATOR_POWER, contract.CC_COMMAND), n=50)
    assert cli.main(["analyze", str(bag)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "/gyropto/generator/power" in err and "/gyropto/coupling/cc_command" in err
    assert "/gyropto/joint_states" not in err.split(";")[0]  # present: not named as missing


def test_no_speed_topic_is_named(tmp_path, capsys):
    from gyropto_ros.io import contract

    bag = contract_bag(tmp_path / "bag", skip=(contract.JOINT_STATES, contract.SIM_TRUTH), n=50)
    assert cli.main(["analyze", str(bag)]) == 2
    assert "/gyropto/joint_states or /gyropto/sim/truth" in capsys.readouterr().err


@pytest.mark.parametrize("damage", ["truncate", "garbage", "no_metadata", "not_a_bag"])
def test_broken_bag_is_a_one_line_error_without_traceback(tmp_path, damage):
    bag = contract_bag(tmp_path / "bag", n=200)
    mcap = next(bag.glob("*.mcap"))
    if damage == "truncate":
        mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size * 2 // 3])
    elif damage == "garbage":
        mcap.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    elif damage == "no_metadata":
        (bag / "metadata.yaml").unlink()
    else:
        bag = tmp_path / "nothing_here"
    r = subprocess.run([sys.executable, "-m", "gyropto_ros.cli", "analyze", str(bag)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gyropto analyze: bag ") and str(bag) in lines[0], r.stderr
