"""controller_node under use_sim_time: the watchdog on a sim clock that lags the measurements, and commands
timed by the stamps when the clock leads them (a module of its own: the module-scoped controller of
test_controller_node would answer this test's measurements too)."""

from types import SimpleNamespace

import pytest
from controller_rig import SAFE, Rig, seen

from gyropto_ros.io import contract
from gyropto_ros.io.convert import nanoseconds, set_stamp
from gyropto_ros.io.processes import interrupt, ros_arguments, start

pytestmark = pytest.mark.ros


@pytest.fixture
def sim_time_controller(ros_context, tmp_path):
    """A controller_node on sim time, the test's Rig connected to it, and ``tick(t)`` publishing /clock at t [s].
    The node must exit 0 at the end."""
    from rosgraph_msgs.msg import Clock

    proc = start("controller_node", *ros_arguments({"use_sim_time": True}), log_dir=tmp_path)
    rig = None
    try:
        assert seen(ros_context, proc), (tmp_path / "controller_node.log").read_text()
        rig = Rig(ros_context)
        clock = rig.node.create_publisher(Clock, contract.CLOCK, contract.CLOCK_QOS)

        def tick(t):
            msg = Clock()
            set_stamp(msg.clock, nanoseconds(t))
            clock.publish(msg)

        assert rig.wait_connected() and rig.spin(10.0, lambda: clock.get_subscription_count() > 0)
        yield SimpleNamespace(rig=rig, tick=tick)
    finally:
        if rig is not None:
            rig.close()
        code, _ = interrupt(proc)
        assert code == 0


def test_sim_time_watchdog_counts_a_measurement_as_arrived_no_earlier_than_its_stamp(sim_time_controller):
    """Under use_sim_time the node's clock follows /clock, which rclpy takes best effort: when /clock samples
    are lost the clock lags the measurements (seen in lockstep). A lagging clock must not make the watchdog
    fire when /clock catches up; with no measurements, sim time still makes it fire."""
    rig, tick = sim_time_controller.rig, sim_time_controller.tick
    rig.k = 200  # stamps from 1.0 s
    tick(1.0)
    rig.spin(0.3)
    rig.lockstep(40)  # stamps 1.0 … 1.195 s while /clock stays at 1.0 (its samples "lost")
    tick(1.2)  # /clock catches up: the watchdog timer (sim time) runs again
    rig.spin(0.5)
    assert len(rig.commands) == 40, "the watchdog fired: it took the lagging clock for the arrival time"
    assert not any(d[2].get("watchdog") == "stale" for d in rig.diagnostics)
    tick(1.5)  # 0.3 s of sim time with no measurement: stale (watchdog_timeout 0.1 s)
    assert rig.spin(3.0, lambda: len(rig.commands) > 40), "no safe command in sim time"
    assert rig.commands[40] == SAFE


def test_sim_time_commands_follow_the_stamps_when_the_clock_leads_them(sim_time_controller):
    """A lockstep simulator that went on after a command timeout has its /clock ahead of the measurements the
    controller still answers. On sim time a measurement's time is its stamp, so the commands are those of the
    pure Controller fed the stamps as arrival times (a replayed bag gives them bit for bit), not of a rate limit
    frozen by a clock that stood still ahead of them."""
    from gyropto_ros.control import Controller
    from gyropto_ros.control.config import load_controller_config
    from gyropto_ros.io.convert import joint_positions, stamp_seconds

    rig = sim_time_controller.rig
    sim_time_controller.tick(1.3)  # ahead of every stamp below, and standing still
    rig.spin(0.3)
    rig.k = 200
    sent = [rig.measurement() for _ in range(40)]  # stamps 1.0 … 1.195 s
    for m in sent:
        expected = len(rig.commands) + 1
        rig.pub.publish(m)
        assert rig.spin(5.0, lambda e=expected: len(rig.commands) >= e), f"no command for {len(rig.commands)}"

    def offline(arrival):
        controller = Controller(load_controller_config())
        return [controller.on_measurement(stamp_seconds(m.header.stamp), joint_positions(m, list(m.name)), None,
                                          arrival(stamp_seconds(m.header.stamp))).coupling_cc for m in sent]

    on_stamps, on_clock = offline(lambda stamp: stamp), offline(lambda stamp: max(stamp, 1.3))
    assert on_stamps != on_clock  # the case tells them apart: the rate limit ramps on stamps, freezes on the clock
    assert rig.commands == on_stamps, (rig.commands[:5], on_stamps[:5])
