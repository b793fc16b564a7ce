"""io.wait.SubscriptionPump, the simulator loop's spin_once: delivers every queued message, stops on shutdown."""

import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros


def test_pump_runs_the_callbacks_of_all_queued_messages_and_times_out_when_there_are_none():
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from gyropto_ros.io.wait import SubscriptionPump

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("pump_test", context=ctx)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    got = []
    sub = node.create_subscription(Float64, "pump_test", lambda m: got.append(m.data), qos)
    pub = node.create_publisher(Float64, "pump_test", qos)
    pump = SubscriptionPump(ctx, [sub])
    deadline = time.monotonic() + 5
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    for i in range(20):
        pub.publish(Float64(data=float(i)))
    deadline = time.monotonic() + 5
    while len(got) < 20 and time.monotonic() < deadline:
        pump.spin_once(0.1)
    assert got == [float(i) for i in range(20)]
    t0 = time.monotonic()
    assert pump.spin_once(0.05) == 0
    assert 0.04 < time.monotonic() - t0 < 1.0
    rclpy.shutdown(context=ctx)
    from rclpy.executors import ExternalShutdownException

    with pytest.raises(ExternalShutdownException):
        pump.spin_once(0.05)
    node.destroy_node()


def test_node_pump_serves_subscriptions_in_turn_timers_and_services_like_the_executor():
    import threading

    import rclpy
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from gyropto_ros.io.wait import NodePump

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("node_pump_test", context=ctx)
    node.declare_parameter("gain", 1.0)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    order, ticks = [], []
    subs = [node.create_subscription(Float64, topic, lambda m, t=topic: order.append((t, m.data)), qos)
            for topic in ("pump_a", "pump_b")]
    node.create_timer(0.02, lambda: ticks.append(time.monotonic()))
    pubs = [node.create_publisher(Float64, topic, qos) for topic in ("pump_a", "pump_b")]
    pump = NodePump(node)
    deadline = time.monotonic() + 5
    while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
        time.sleep(0.01)
    for i in range(3):  # both queues filled before the pump looks: taken in turn, as the executor does
        pubs[0].publish(Float64(data=float(i)))
        pubs[1].publish(Float64(data=float(i)))
    time.sleep(0.1)
    ticks.clear()
    assert pump.spin_once(0.1) >= 6
    assert order == [(t, float(i)) for i in range(3) for t in ("pump_a", "pump_b")]
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.3:
        pump.spin_once(0.5)
    assert 10 <= len(ticks) <= 20  # the 20 ms timer, woken by the wait set

    # a parameter service request from another node (spun in a thread) is answered
    client_node = rclpy.create_node("node_pump_client", context=ctx)
    client = client_node.create_client(SetParameters, "/node_pump_test/set_parameters")
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(client_node)
    spinner = threading.Thread(target=lambda: executor.spin_until_future_complete(done, timeout_sec=10.0))
    request = SetParameters.Request(parameters=[ParameterMsg(name="gain", value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=2.5))])
    deadline = time.monotonic() + 5
    while not client.service_is_ready() and time.monotonic() < deadline:
        pump.spin_once(0.05)
    done = client.call_async(request)
    spinner.start()
    deadline = time.monotonic() + 5
    while not done.done() and time.monotonic() < deadline:
        pump.spin_once(0.05)
    spinner.join(5.0)
    assert done.done() and done.result().results[0].successful
    assert node.get_parameter("gain").value == 2.5
    assert subs[0].handle is not None

    rclpy.shutdown(context=ctx)
    with pytest.raises(ExternalShutdownException):
        pump.spin_once(0.05)
    pump.destroy()
    executor.shutdown()
    client_node.destroy_node()
    node.destroy_node()


def test_the_installed_rclpy_has_every_internal_the_lean_pumps_use():
    from gyropto_ros.io.wait import RCLPY_CHECKED, installed_rclpy_version, rclpy_internals_problems

    problems = rclpy_internals_problems()
    assert not problems, (
        f"rclpy {installed_rclpy_version()} changed internals that gyropto_ros/io/wait.py uses (checked against "
        f"rclpy {RCLPY_CHECKED}); the nodes fall back to rclpy's executor until wait.py is adapted:\n  "
        + "\n  ".join(problems))
    assert installed_rclpy_version() == RCLPY_CHECKED, (
        f"rclpy {installed_rclpy_version()} is installed, io/wait.py was checked against {RCLPY_CHECKED}: re-read "
        "the internals listed in rclpy_internals_problems() in the new rclpy, then update RCLPY_CHECKED and the pin "
        "in requirements.txt")
    requirements = (Path(__file__).resolve().parent.parent / "requirements.txt").read_text()
    assert f"ros-jazzy-rclpy[fastrtps]=={RCLPY_CHECKED}" in requirements


def test_the_internals_check_names_what_is_missing(monkeypatch):
    from rclpy.impl.implementation_singleton import rclpy_implementation

    from gyropto_ros.io import wait

    monkeypatch.delattr(rclpy_implementation.WaitSet, "get_ready_entities")
    assert wait.rclpy_internals_problems() == ["rclpy_implementation.WaitSet.get_ready_entities is missing"]


def _send_signal_soon(signum, delay=0.2):
    import os
    import threading

    timer = threading.Timer(delay, os.kill, (os.getpid(), signum))
    timer.start()
    return timer


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_wakes_a_waiting_pump_at_once_and_stops_it_between_callbacks(signame):
    import signal

    import rclpy
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64

    from gyropto_ros.io.stop import SIGNALS, StopRequest, StopRequested
    from gyropto_ros.io.wait import NodePump, SubscriptionPump

    hangup = signal.signal(signal.SIGHUP, signal.SIG_DFL)  # as a terminal starts a node (nohup would ignore it)
    before = {s: signal.getsignal(s) for s in SIGNALS}  # SIG_IGN under nohup or `cmd &`
    stop = StopRequest()
    assert signal.getsignal(getattr(signal, signame)) is not before[getattr(signal, signame)], "taken over"
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("stop_test", context=ctx)
    try:
        stop.attach(ctx)
        sub = node.create_subscription(Float64, "stop_test", lambda m: None, QoSProfile(depth=10))
        for pump in (SubscriptionPump(ctx, [sub], stop=stop), NodePump(node, stop=stop)):
            stop.signal_name = None
            _send_signal_soon(getattr(signal, signame))
            t0 = time.monotonic()
            with pytest.raises(StopRequested, match=signame):
                for _ in range(10):
                    pump.spin_once(5.0)
            # woken by the guard condition, not by a timeout (NodePump's waits are at most 50 ms long)
            assert time.monotonic() - t0 < 0.2 + (1.0 if isinstance(pump, SubscriptionPump) else 0.06)
            assert ctx.ok(), "the context stays valid: the node still publishes on its way out"
            pump.destroy()
    finally:
        stop.close()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        restored = {s: signal.getsignal(s) for s in before}
        signal.signal(signal.SIGHUP, hangup)
    assert restored == before  # restored, whatever they were


def test_a_hangup_ignored_as_under_nohup_stays_ignored_and_the_other_signals_still_stop():
    import os
    import signal

    from gyropto_ros.io.stop import SIGNALS, StopRequest, StopRequested

    before = {s: signal.getsignal(s) for s in SIGNALS}
    signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as nohup starts a process
    try:
        stop = StopRequest()
        try:
            assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) == stop._on_signal
            os.kill(os.getpid(), signal.SIGHUP)  # discarded by the kernel: the process lives on
            assert not stop.requested
            os.kill(os.getpid(), signal.SIGTERM)
            assert stop.requested  # the Python-level handler ran as os.kill returned
            with pytest.raises(StopRequested, match="SIGTERM"):
                stop.check()
        finally:
            stop.close()
        assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


def test_node_pump_runs_a_queued_message_before_a_timer_due_in_the_same_wake_up():
    """A watchdog that fell due while its node was stalled must first see the measurement that arrived."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from gyropto_ros.io.wait import NodePump

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("order_test", context=ctx)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    order = []
    node.create_subscription(Float64, "order_test", lambda m: order.append("message"), qos)
    pub = node.create_publisher(Float64, "order_test", qos)
    pump = NodePump(node)
    try:
        deadline = time.monotonic() + 5
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        pump.spin_once(0.0)  # the cold set (services) served: the next call only waits on the hot one
        node.create_timer(0.05, lambda: order.append("timer"))
        pub.publish(Float64(data=1.0))
        time.sleep(0.2)  # the node "stalls": the timer falls due with the message queued
        pump.spin_once(0.1)
        assert order[:2] == ["message", "timer"], order
    finally:
        pump.destroy()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_the_executor_fallback_serves_the_node_and_the_stop_request():
    import signal

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from gyropto_ros.io.stop import StopRequest, StopRequested
    from gyropto_ros.io.wait import ExecutorPump, node_pump, subscription_pump

    stop = StopRequest()
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("fallback_test", context=ctx)
    try:
        stop.attach(ctx)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        got = []
        sub = node.create_subscription(Float64, "fallback_test", lambda m: got.append(m.data), qos)
        pub = node.create_publisher(Float64, "fallback_test", qos)
        other = subscription_pump(node, [sub], stop=stop, lean=False)
        assert isinstance(other, ExecutorPump)
        other.destroy()
        pump = node_pump(node, stop=stop, lean=False)
        assert isinstance(pump, ExecutorPump)
        deadline = time.monotonic() + 5
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        pub.publish(Float64(data=3.0))
        deadline = time.monotonic() + 5
        while not got and time.monotonic() < deadline:
            pump.spin_once(0.05)
        assert got == [3.0]
        _send_signal_soon(signal.SIGTERM, 0.1)
        with pytest.raises(StopRequested, match="SIGTERM"):
            pump.spin()
    finally:
        stop.close()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
