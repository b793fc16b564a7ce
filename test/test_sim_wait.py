"""io.wait.SubscriptionPump, the simulator loop's spin_once: delivers every queued message, stops on shutdown."""

import time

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
