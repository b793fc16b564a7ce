"""Two complete loops side by side on one domain: ``rig1`` in lockstep at 200 Hz and ``rig2`` in real time at
100 Hz, each wave_node + sim_node + controller_node in its own namespace, each simulator's clock remapped into
its namespace (``clock_topic: clock``, as the launch argument does) so that nobody publishes the global /clock.
Each loop stays in its namespace (topics, commands, the graph), names its diagnostics by the fully qualified
node names, and runs at its own rate."""

import threading
import time

import numpy as np
import pytest
from sim_ros import Spinner

from gyropto_ros.io.convert import stamp_seconds
from gyropto_ros.io.processes import wait_until

pytestmark = pytest.mark.ros

RIGS = {
    "rig1": {"sim_node": {"mode": "lockstep", "control_rate": 200.0}},
    "rig2": {"sim_node": {"mode": "real_time", "control_rate": 100.0},
             "controller_node": {"use_sim_time": False}},  # real time: the controller on the wall clock, as on a rig
}
NODES = ("wave_node", "sim_node", "controller_node")


class Watcher:
    """Everything both loops publish, from outside: joint_states (arrival time, stamp, publication time) and
    commands per rig, anything on the default namespace's topics or on the global /clock, the diagnostics status
    names."""

    def __init__(self, context):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        from gyropto_ros.io import contract

        self.node = Node("namespace_watcher", context=context)
        self.lock = threading.Lock()
        self.joint_states = {rig: [] for rig in RIGS}
        self.commands = {rig: [] for rig in RIGS}
        self.stray: list[str] = []
        self.statuses: dict[str, str] = {}  # status name -> hardware_id
        reliable = contract.MEASUREMENT_PUBLISH
        # A queue for the whole run: a reliable reader's KEEP_LAST queue that fills up (this process starved of
        # CPU while rig1's lockstep runs at several hundred Hz) drops its oldest samples, which the test would
        # count as lost by the loop.
        deep = contract.profile(contract.Qos(20000))
        for rig in RIGS:
            self.node.create_subscription(JointState, contract.resolve(contract.JOINT_STATES, rig),
                                          lambda m, info, rig=rig: self._add(self.joint_states[rig], m, info), deep)
            self.node.create_subscription(Float64, contract.resolve(contract.CC_COMMAND, rig),
                                          lambda m, rig=rig: self._add(self.commands[rig], None), deep)
        for topic, msg_type in ((contract.absolute(contract.JOINT_STATES), JointState),
                                (contract.absolute(contract.CC_COMMAND), Float64), (contract.CLOCK, Clock)):
            self.node.create_subscription(msg_type, topic, lambda m, topic=topic: self.stray.append(topic), reliable
                                          if topic != contract.CLOCK else contract.CLOCK_QOS)
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics,
                                      contract.DIAGNOSTICS_QOS)

    def _add(self, rows, msg, info=None):
        # the publication time (the DDS source timestamp) says when the simulator sent it; the arrival, when this
        # test's own process, starved on a loaded machine, got round to taking it
        stamp = stamp_seconds(msg.header.stamp) if msg is not None else None
        published = info["source_timestamp"] * 1e-9 if info is not None else None
        with self.lock:
            rows.append((time.monotonic(), stamp, published))

    def _on_diagnostics(self, msg):
        with self.lock:
            for s in msg.status:
                self.statuses[s.name] = s.hardware_id

    def count(self, rows) -> int:
        with self.lock:
            return len(rows)

    def since(self, rows, t0: float) -> np.ndarray:
        with self.lock:
            return np.array([r for r in rows if r[0] >= t0], dtype=float)


def pace(published: np.ndarray, stamp: np.ndarray, points: int = 80) -> float:
    """Sim seconds per wall second: the Theil-Sen slope (median of pairwise slopes) of stamp against the
    publication time over ``points`` evenly spaced samples. A stall of the machine (up to ~100 ms, then a burst
    that catches up) moves a few points off the line; the median ignores them where a fit or the two ends would
    not."""
    idx = np.unique(np.linspace(0, len(published) - 1, points).astype(int))
    i, j = np.triu_indices(len(idx), k=1)
    dt = published[idx][j] - published[idx][i]
    ok = dt > 0.2  # pairs far enough apart in wall time that a burst does not decide the slope
    return float(np.median((stamp[idx][j] - stamp[idx][i])[ok] / dt[ok]))


def test_two_namespaced_loops_side_by_side(ros_context, tmp_path):
    from gyropto_ros.io import contract
    from gyropto_ros.io.closed_loop import ClosedLoop

    watcher = Watcher(ros_context)
    spinner = Spinner(ros_context, watcher.node)
    loops = {}
    try:
        for rig, overrides in RIGS.items():
            loops[rig] = ClosedLoop(tmp_path / rig, "harmonic_seed", duration=0.0, record=False,
                                    overrides=overrides, namespace=rig, clock_topic="clock").start()
        t0 = time.monotonic()  # both loops run from here
        enough = lambda: all(len(watcher.since(watcher.joint_states[r], t0)) >= 400 for r in RIGS)  # noqa: E731
        ran = wait_until(enough, 25.0)  # the Spinner thread delivers the messages
        for loop in loops.values():
            loop.check_alive(allow_exit=())
        graph = {rig: {name: (watcher.node.get_publishers_info_by_topic(contract.resolve(name, rig)),
                              watcher.node.get_subscriptions_info_by_topic(contract.resolve(name, rig)))
                       for name in (contract.JOINT_STATES, contract.CC_COMMAND)} for rig in RIGS}
        # topics someone publishes (the watcher's own subscriptions put /gyropto/... and /clock in the graph)
        topics = [name for name, _ in watcher.node.get_topic_names_and_types()
                  if watcher.node.get_publishers_info_by_topic(name)]
        assert ran, {rig: watcher.count(watcher.joint_states[rig]) for rig in RIGS}
    finally:
        for loop in loops.values():
            loop.stop()
            loop.close()
        spinner.stop()
        watcher.node.destroy_node()

    # nothing in the default namespace, nobody on the global /clock
    assert watcher.stray == []
    assert not [t for t in topics if t.startswith(contract.NAMESPACE + "/") or t == contract.CLOCK], topics
    assert {f"/{rig}/clock" for rig in RIGS} <= set(topics)
    for rig, by_topic in graph.items():
        # each rig's measurements come from its own simulator, its commands from its own controller, and
        # only its own nodes take them
        (js_pubs, js_subs), (cmd_pubs, cmd_subs) = by_topic[contract.JOINT_STATES], by_topic[contract.CC_COMMAND]
        assert {(p.node_namespace, p.node_name) for p in js_pubs} == {(f"/{rig}", "sim_node")}
        assert {(p.node_namespace, p.node_name) for p in cmd_pubs} == {(f"/{rig}", "controller_node")}
        assert {s.node_name for s in js_subs if s.node_namespace == f"/{rig}"} == {"controller_node"}
        assert {s.node_name for s in cmd_subs if s.node_namespace == f"/{rig}"} == {"sim_node"}
        assert {s.node_namespace for s in js_subs + cmd_subs} <= {f"/{rig}", "/"}  # "/": the watcher
    # the diagnostics name each node by its fully qualified name; the hardware id is the device (namespace)
    for rig in RIGS:
        for node in NODES:
            assert watcher.statuses.get(f"/{rig}/{node}") == rig, watcher.statuses
    assert not [n for n in watcher.statuses if n.startswith(contract.NAMESPACE + "/")], watcher.statuses

    rates = {}
    for rig, overrides in RIGS.items():
        rate = overrides["sim_node"]["control_rate"]
        js = watcher.since(watcher.joint_states[rig], t0)
        stamp, published = js[:, 1], js[:, 2]
        # its own grid: one joint_states per control period of sim time, none lost, none from elsewhere
        # (a loaded test process may miss a few of a catch-up burst: what arrives is on the grid, in order)
        steps = np.diff(stamp)
        assert np.all(steps > 0) and np.allclose(np.round(stamp * rate), stamp * rate, atol=1e-6), rig
        assert np.median(steps) == pytest.approx(1.0 / rate, abs=1e-9), rig
        assert len(js) >= 0.95 * (round((stamp[-1] - stamp[0]) * rate) + 1), rig
        # one command per measurement its own controller took: the controller takes joint_states best effort, so
        # a loaded machine costs the real-time loop a few; a controller fed the other rig's joint_states too
        # would command at twice its rate or more
        commands = len(watcher.since(watcher.commands[rig], t0))
        assert 0.8 * len(js) <= commands <= 1.05 * len(js) + 5, (rig, commands, len(js))
        rates[rig] = pace(published, stamp)
    # rig2 is paced by the wall clock: one sim second per wall second, 100 joint_states a second
    assert rates["rig2"] == pytest.approx(1.0, abs=0.1), rates
    # rig1 runs as fast as its loop answers (lockstep), with its own clock: at 200 Hz on its own 5 ms grid
    assert rates["rig1"] > 0.2, rates
