"""controller_node's predictive mode on ROS: the wave/elevation subscription feeds the planner. In a module of its
own: the controller of test_controller_node.py's module fixture answers the same topics while it runs."""

import math

import pytest
from controller_rig import Rig, seen

from gyropto_ros.io import contract
from gyropto_ros.io.processes import interrupt, ros_arguments, start

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def context(ros_module_context):
    return ros_module_context


def test_with_a_wave_preview_the_predictive_mode_chooses_from_the_candidates(context, tmp_path):
    """With the sea ahead the planner's choice shows in the diagnostics (law_plan, one of the candidates); the
    other node tests run without a wave stream, where the law alone commands (law_plan NaN)."""
    from geometry_msgs.msg import PointStamped

    from gyropto_ros.control.predict import CANDIDATES
    from gyropto_ros.io.convert import nanoseconds, set_stamp

    proc = start("controller_node", *ros_arguments({"plan_device_file": "gyropto.yaml", "law_plan_horizon": 4.0,
                                                     "law_plan_peak_frequency": 70.0 / 22.54,
                                                     "watchdog_timeout": 0.5}), log_dir=tmp_path)
    rig = None
    try:
        assert seen(context, proc), (tmp_path / "controller_node.log").read_text()
        rig = Rig(context)
        waves = rig.node.create_publisher(PointStamped, contract.WAVE_ELEVATION,
                                          contract.publisher_qos(contract.WAVE_ELEVATION))
        # the node compiles the mode's kernels before it configures (≈ 10 s on a cold numba cache, as in a fresh
        # clone; longer under load), so its topics come that much later than its name in the graph
        assert rig.wait_connected(60.0) and rig.spin(10.0, lambda: waves.get_subscription_count() > 0)
        for i in range(int(12.0 / 0.02) + 1):  # 12 s of a harmonic sea
            msg = PointStamped()
            set_stamp(msg.header.stamp, nanoseconds(0.02 * i))
            msg.point.z = 0.2 * math.sin(70.0 / 22.54 * 0.02 * i)
            waves.publish(msg)
        rig.spin(1.0)
        # 5.5 s of stamps (the preview lets choices be made up to 5.9 s): on the wall clock the node does not wait for
        # a choice, which takes effect at the first measurement law_plan_delay (0.25 s) after its own once it is done
        rig.lockstep(int(5.5 / 0.005))

        def chose():
            values = [d[2].get("law_plan") for d in rig.diagnostics]
            return any(v not in (None, "nan") and float(v) in CANDIDATES for v in values)

        assert rig.spin(5.0, chose), rig.diagnostics[-1:]
    finally:
        if rig is not None:
            rig.close()
        code, _ = interrupt(proc)
    assert code == 0, (tmp_path / "controller_node.log").read_text()
