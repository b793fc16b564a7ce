"""The real stack recorded and replayed: a 60 s lockstep run at 200 Hz (wave_node, sim_node,
controller_node) recorded by bag_record loses nothing (the publishers' own counts are in the same bag, on
/diagnostics), and replaying its joint_states (each with the c_c applied over its period) into a fresh
controller, in lockstep through bag_play's handshake, gives the same cc_command sequence, bit for bit."""

import time

import pytest
from bag_helpers import ENV, context_in_domain, new_context, watch_recorder

from gyropto_ros.config import config_path
from gyropto_ros.io import contract
from gyropto_ros.io.convert import stamp_nanoseconds
from gyropto_ros.io.processes import interrupt, ros_arguments, start, wait_for_node, wait_until

pytestmark = pytest.mark.ros
_bag_context = pytest.fixture(name="bag_context")(context_in_domain)

DURATION = 30.0  # s of sim time
RATE = 200.0  # Hz
A = contract.absolute


def last_status(diagnostics, node):
    """The values of the last DiagnosticStatus of ``node`` ("<node>: ...") in a bag's /diagnostics."""
    values = None
    for _, msg in diagnostics:
        for s in msg.status:
            if s.name.rsplit("/", 1)[-1] == node:  # the status name is the node's fully qualified name
                values = {kv.key: kv.value for kv in s.values}
    return values


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    import rclpy
    from rclpy.node import Node

    tmp = tmp_path_factory.mktemp("e2e")
    bag = tmp / "bag"
    context = new_context()
    observer = Node("e2e_observer", context=context)
    sim_time = {"use_sim_time": True}
    procs = {}
    recorded = watch_recorder(observer)
    try:
        procs["bag_record"] = start("bag_record", *ros_arguments({"output": str(bag), "diagnostics_period": 0.2}),
                                    log_dir=tmp, env=ENV)
        assert wait_for_node(observer, "bag_record", proc=procs["bag_record"])
        procs["controller_node"] = start("controller_node", *ros_arguments(sim_time, [config_path("controller.yaml")]),
                                         log_dir=tmp, env=ENV)
        assert wait_for_node(observer, "controller_node", proc=procs["controller_node"])
        t0 = time.monotonic()
        procs["sim_node"] = start("sim_node", *ros_arguments({"mode": "lockstep", "duration": DURATION,
                                                              "control_rate": RATE}, [config_path("sim.yaml")]),
                                  log_dir=tmp, env=ENV)
        # The sim publishes from its first period on, VOLATILE: what it sends before the recorder has matched
        # its writers is lost to any recorder. It waits for the first η sample, re-sending /clock meanwhile:
        # the wave node starts once the recorder has the sim's /clock, i.e. has discovered the sim.
        assert wait_until(lambda: int(recorded.get(contract.CLOCK, 0)) > 0, 60.0, observer), recorded
        wait_until(lambda: False, 0.5, observer)  # the sim's other endpoints, discovered with the same exchange
        procs["wave_node"] = start("wave_node", *ros_arguments({**sim_time, "preset": "jonswap_default", "seed": 1},
                                                               [config_path("wave.yaml")]), log_dir=tmp, env=ENV)
        procs["sim_node"].wait(timeout=240)
        wall = time.monotonic() - t0
        wait_until(lambda: False, 1.0, observer)  # the controller's last replies and diagnostics
    finally:
        for name in ("controller_node", "wave_node", "sim_node", "bag_record"):
            if name in procs:
                interrupt(procs[name], timeout=10.0)
        observer.destroy_node()
        rclpy.shutdown(context=context)
    logs = {name: (tmp / f"{name}.log").read_text() for name in procs}
    return bag, procs, logs, wall


def test_live_run_is_recorded_without_loss(live_run):
    from gyropto_ros.io import bags

    bag, procs, logs, wall = live_run
    assert procs["sim_node"].returncode == 0, logs["sim_node"]
    assert procs["bag_record"].returncode == 0, logs["bag_record"]
    info = bags.bag_info(bag)
    counts = {name: t.count for name, t in info.topics.items()}
    diagnostics = bags.read_topics(bag, [contract.DIAGNOSTICS])[contract.DIAGNOSTICS]
    sim = last_status(diagnostics, "sim_node")
    assert sim is not None, f"no sim_node diagnostics in the bag: {counts}"
    periods = int(sim["periods"])
    assert periods >= DURATION * RATE - 1, sim
    # the sim publishes one of each per period; the publishers' own counts, recorded in the same bag
    # the sim publishes one of each at t = 0 and after each period (sim_node._run_lockstep)
    for topic in (contract.JOINT_STATES, contract.SIM_TRUTH, contract.GENERATOR_POWER):
        assert counts[A(topic)] == periods + 1, f"{topic}: {counts[A(topic)]} in the bag, {periods + 1} published"
    controller = last_status(diagnostics, "controller_node")
    measurements = int(controller["measurements"])
    assert counts[A(contract.CONTROLLER_ESTIMATE)] == measurements, controller
    # one command per measurement, plus the safe commands of watchdog events and of the shutdown (the
    # controller does not count its commands: this is a lower bound)
    assert counts[A(contract.CC_COMMAND)] >= measurements, (counts, controller)
    print(f"recorded {sum(counts.values())} messages of a {DURATION:g} s run in {wall:.1f} s wall")


def answered_measurements(bag):
    """What the live controller saw and said: the joint_states it answered (their header stamps are
    those of its estimates) and, per answer, its command (published just before the estimate)."""
    from gyropto_ros.io import bags

    data = bags.read_topics(bag, [A(contract.CONTROLLER_ESTIMATE), A(contract.CC_COMMAND)])
    estimates, commands = data[A(contract.CONTROLLER_ESTIMATE)], data[A(contract.CC_COMMAND)]
    stamps = {stamp_nanoseconds(m.header.stamp) for _, m in estimates}
    replies, j = [], 0
    for received, _ in estimates:
        while j + 1 < len(commands) and commands[j + 1][0] <= received:
            j += 1
        replies.append(commands[j][1].data)
    return stamps, replies


def replay_input(live_bag, path, answered):
    """The live bag's joint_states that the controller answered, stamps and offers kept (a measurement lost
    before the controller matched the sim is not replayed)."""
    from gyropto_ros.io import bags

    info = bags.bag_info(live_bag)
    topic = A(contract.JOINT_STATES)
    js = {stamp for stamp, m in bags.read_topics(live_bag, [topic])[topic]
          if stamp_nanoseconds(m.header.stamp) in answered}
    w = bags.BagWriter(path)
    w.add_topic(topic, info.topics[topic].msgtype, info.topics[topic].offered_qos)
    for _, _, stamp, data in bags.read_messages(live_bag, [topic]):
        if stamp in js:
            w.write(topic, stamp, data)
    w.close()
    return path


def test_replay_into_a_fresh_controller_gives_the_same_commands(live_run, bag_context, tmp_path):
    from rclpy.node import Node

    from gyropto_ros.io import bags

    bag, _, _, _ = live_run
    answered, live = answered_measurements(bag)
    # the replay gets what the live controller got (its estimates say which); how many that is, is the
    # live run's business (a best-effort subscriber on a loaded machine), not the replay's
    assert len(live) >= 0.5 * DURATION * RATE, len(live)
    source = replay_input(bag, tmp_path / "input", answered)
    node = Node("replay_observer", context=bag_context)
    # offline replay on sim time with no /clock: a measurement's arrival is its stamp on sim time, live and
    # replayed (the rate limit counts arrival time), and with the node's clock at 0 the watchdog never fires
    controller = start("controller_node", *ros_arguments({"use_sim_time": True}, [config_path("controller.yaml")]),
                       log_dir=tmp_path, env=ENV)
    player = None
    try:
        assert wait_for_node(node, "controller_node", proc=controller)
        player = start("bag_play", *ros_arguments({
            "bag": str(source), "as_fast_as_possible": True, "handshake_topic": "joint_states",
            "handshake_reply": "coupling/cc_command", "handshake_output": str(tmp_path / "replies"),
            # a reply later than this is a controller starved of CPU, not a replay that differs: wait it out
            "handshake_timeout": 10.0}),
            log_dir=tmp_path, env=ENV)
        player.wait(timeout=300)
    finally:
        for proc in (player, controller):
            if proc is not None and proc.poll() is None:
                interrupt(proc, timeout=10.0)
        node.destroy_node()
    log = (tmp_path / "bag_play.log").read_text()
    assert player.returncode == 0, log
    assert "0 handshake timeouts" in log, log
    replayed = [m.data for _, m in bags.read_topics(tmp_path / "replies", [A(contract.CC_COMMAND)])
                [A(contract.CC_COMMAND)]]
    assert len(replayed) == len(live), (len(replayed), len(live))
    # bit for bit: the applied c_c rides in the measurement it belongs to, so nothing depends on arrival order
    diff = [abs(a - b) for a, b in zip(live, replayed, strict=True)]
    worst = max(range(len(diff)), key=diff.__getitem__)
    assert diff[worst] == 0.0, (f"{sum(d > 0 for d in diff)} of {len(live)} commands differ; worst at {worst}: "
                                f"live {live[worst]}, replayed {replayed[worst]}")
    print(f"replayed {len(live)} commands, all identical")
