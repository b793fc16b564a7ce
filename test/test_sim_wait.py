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
