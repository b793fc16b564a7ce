"""controller_node as a process: one command per measurement, watchdog, bad input, parameters,
lifecycle, rig options."""

import math
import time

import pytest
from controller_rig import SAFE, Rig, seen

from gyropto_ros.io.processes import interrupt, ros_arguments, start

pytestmark = pytest.mark.ros
WATCHDOG_TIMEOUT = 0.5  # [s] the module's controller's


@pytest.fixture(scope="module")
def context(ros_module_context):
    return ros_module_context


@pytest.fixture(scope="module")
def controller(context, tmp_path_factory):
    log = tmp_path_factory.mktemp("controller")
    # watchdog_timeout 0.5 s: the lockstep tests below count one command per measurement, and a 2-core machine
    # that stalls this process for ~100 ms would otherwise (rightly) trip the 0.1 s watchdog in between
    proc = start("controller_node", *ros_arguments({"coupling_cc_nominal": 0.1, "coupling_cc_rate_max": 1.0,
                                                          "law_speed_exponent": 0.0, "law_deficit_gain": 0.0,
                                                          "watchdog_timeout": WATCHDOG_TIMEOUT}),
                 log_dir=log)
    try:
        assert seen(context, proc), (log / "controller_node.log").read_text()
        rig = Rig(context, watchdog_timeout=WATCHDOG_TIMEOUT)
        assert rig.wait_connected(), "controller_node never subscribed joint_states"
        rig.spin(0.5)
    except BaseException:  # the node must not outlive a set-up that failed (it would answer later tests' rigs)
        interrupt(proc)
        raise
    yield proc, rig, log
    rig.close()
    code, seconds = interrupt(proc)
    assert code == 0 and seconds < 5.0, (code, seconds, (log / "controller_node.log").read_text())


def test_answers_each_measurement_exactly_once_with_command_and_estimate(controller):
    _, rig, _ = controller
    rig.commands.clear(), rig.estimates.clear()
    rig.lockstep(300)
    rig.spin(0.05)  # nothing more may come (shorter than the watchdog timeout)
    assert len(rig.commands) == 300
    assert len(rig.estimates) == 300
    last = rig.estimates[-1]
    assert list(last.name) == ["spin_axis", "flywheel", "slip", "coupling"]
    assert last.effort[3] == rig.commands[-1]  # the command that answered this measurement
    assert last.velocity[0] == pytest.approx(-70.0, abs=0.5)
    assert last.velocity[2] == pytest.approx(1.0, abs=0.2)
    assert 0 < last.effort[2] < 0.01  # slip variance [rad²/s²]
    # the law went from the safe value to the configured nominal under the rate limit
    assert rig.commands[0] == pytest.approx(SAFE, abs=0.003)
    assert rig.commands[-1] == pytest.approx(0.1, abs=0.003)
    # the rate limit (1.0 N m s/s here) counts the controller's wall time between its commands: seen from here, at
    # most from the previous measurement's sending to this command's arrival
    for k in range(1, 300):
        assert abs(rig.commands[k] - rig.commands[k - 1]) <= 1.0 * (rig.received[k] - rig.published[k - 1]) + 1e-9


def test_nan_measurement_is_answered_rejected_and_counted(controller):
    _, rig, _ = controller
    rig.settle()  # a stall since the last test: the watchdog's safe c_c is the command held
    before = len(rig.commands)
    held = rig.commands[-1]
    rig.lockstep(1, positions=[math.nan] * 5)
    assert len(rig.commands) == before + 1 and rig.commands[-1] == held
    assert rig.spin(2.0, lambda: any(d[2].get("rejected_measurements") == "1" for d in rig.diagnostics))


def test_stale_input_commands_safe_cc_and_says_so_on_diagnostics(controller):
    _, rig, _ = controller
    rig.lockstep(20)
    assert rig.commands[-1] == pytest.approx(0.1, abs=0.003)
    n = len(rig.commands)
    rig.diagnostics.clear()
    assert rig.spin(2.0, lambda: len(rig.commands) > n), "no safe command after the measurements stopped"
    assert rig.commands[n] == SAFE
    assert rig.spin(2.0, lambda: any(d[2].get("watchdog") == "stale" for d in rig.diagnostics))
    stale = next(d for d in rig.diagnostics if d[2].get("watchdog") == "stale")
    assert stale[0] == 3  # DiagnosticStatus.STALE
    rig.spin(0.5)
    assert len(rig.commands) == n + 1, "the watchdog commands the safe c_c once"
    # resumes: the law ramps back from the safe value
    rig.lockstep(10)
    assert SAFE < rig.commands[-1] < 0.1


def test_measurements_resuming_at_the_watchdog_deadline_are_each_answered_once(controller):
    """The watchdog's safe c_c comes once, before the answers: a rig whose measurements resume as the deadline
    passes, with that command still unread, counts it apart from them."""
    _, rig, _ = controller
    rig.lockstep(20)
    n = len(rig.commands)
    time.sleep(WATCHDOG_TIMEOUT + 0.05)  # idle, reading nothing: the watchdog's command waits unread, or is late
    rig.lockstep(5)
    assert len(rig.commands) == n + 6 and rig.commands[n] == SAFE, "the safe c_c taken for an answer"
    rig.spin(0.05)  # nothing more may come (shorter than the watchdog timeout)
    assert len(rig.commands) == n + 6


def call(rig, srv_type, name, request, timeout=5.0):
    client = rig.node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout), name
    future = client.call_async(request)
    rig.spin(timeout, future.done)
    rig.node.destroy_client(client)
    return future.result()


def test_runtime_parameters_are_validated_and_bad_ones_rejected_with_a_reason(controller):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    _, rig, _ = controller

    def setp(name, value):
        req = SetParameters.Request()
        if isinstance(value, str):
            v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        else:
            v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        req.parameters = [Parameter(name=name, value=v)]
        return call(rig, SetParameters, "/gyropto/controller_node/set_parameters", req).results[0]

    out_of_range = setp("coupling_cc_max", -1.0)  # outside its descriptor's range: refused by rclpy
    assert not out_of_range.successful and "coupling_cc_max" in out_of_range.reason
    assert "out of range" in out_of_range.reason and "Min: 0.0" in out_of_range.reason
    crossing = setp("coupling_cc_max", 0.004)  # within its range, but below coupling_cc_min: refused by the node
    assert not crossing.successful and "coupling_cc_max = 0.004" in crossing.reason
    assert "must be > coupling_cc_min (0.005)" in crossing.reason
    fixed = setp("safe_ack_timeout", 1.0)  # a node-shell parameter: read-only once the node runs
    assert not fixed.successful and "read-only" in fixed.reason
    good = setp("law_deficit_gain", 2.0)
    assert good.successful, good.reason
    # a string choice: one of its values, or refused with them named; a number where a string is declared too
    unknown = setp("law_identify_float_fit", "joint_or_not")
    assert not unknown.successful and "must be one of inertia, joint, joint_driver" in unknown.reason
    assert not setp("law_identify_float_fit", 1.0).successful
    chosen = setp("law_identify_float_fit", "joint")
    assert chosen.successful, chosen.reason
    from rcl_interfaces.srv import GetParameters
    got = call(rig, GetParameters, "/gyropto/controller_node/get_parameters",
               GetParameters.Request(names=["law_identify_float_fit"])).values[0]
    assert got.string_value == "joint"


def test_parameters_describe_themselves(controller):
    """What `ros2 param describe` shows: the description with its unit, the range, read-only or not."""
    from rcl_interfaces.srv import DescribeParameters

    _, rig, _ = controller
    req = DescribeParameters.Request(names=["coupling_cc_rate_max", "fault_outliers", "stamp_source"])
    rate, outliers, stamps = call(rig, DescribeParameters, "/gyropto/controller_node/describe_parameters",
                                  req).descriptors
    assert "slew limit" in rate.description and "[N m s/s]" in rate.description and not rate.read_only
    assert rate.floating_point_range[0].from_value == 0.0 and rate.floating_point_range[0].to_value == float("inf")
    assert outliers.integer_range[0].from_value == 1 and not outliers.read_only
    assert stamps.read_only and stamps.additional_constraints == "one of: header, arrival"


def test_deactivate_publishes_the_safe_cc_and_stops_answering(controller):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    _, rig, _ = controller
    rig.lockstep(40)
    assert rig.commands[-1] > SAFE + 0.01
    n = len(rig.commands)
    req = ChangeState.Request()
    req.transition.id = Transition.TRANSITION_DEACTIVATE
    assert call(rig, ChangeState, "/gyropto/controller_node/change_state", req).success
    assert rig.spin(2.0, lambda: len(rig.commands) > n)
    assert rig.commands[n] == SAFE
    rig.pub.publish(rig.measurement())
    rig.spin(0.5)
    assert len(rig.commands) == n + 1, "an inactive controller does not answer"


def refused_start(parameters: dict, tmp_path) -> tuple[int, str]:
    """(exit code, log) of a controller_node started with ``parameters`` that must stop it."""
    proc = start("controller_node", *ros_arguments(parameters), log_dir=tmp_path)
    try:
        code = proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    return code, (tmp_path / "controller_node.log").read_text()


def test_bad_parameter_refuses_to_start_with_exit_2_naming_it(tmp_path):
    code, log = refused_start({"coupling_cc_max": -1.0}, tmp_path)
    assert code == 2, log
    assert "coupling_cc_max = -1.0 in parameters of /gyropto/controller_node: must be > 0" in log


def test_a_missing_plan_device_file_refuses_to_start_with_exit_2_naming_it(tmp_path):
    code, log = refused_start({"plan_device_file": "no_such_device.yaml"}, tmp_path)
    assert code == 2, log
    assert "plan_device_file = 'no_such_device.yaml' (parameter of /gyropto/controller_node)" in log


def test_rig_options_renamed_joints_and_float64_multi_array_commands(context, tmp_path):
    """A ros2_control rig: its own joint names and a forward_command_controller topic."""
    names = ["gimbal_pitch", "gimbal_yaw", "ring_joint", "spin_joint", "flywheel_joint"]
    topic = "/coupling_controller/commands"
    proc = start("controller_node", *ros_arguments({"joint_names": names, "command_output": "float64_multi_array",
                                                     "command_topic": topic}), log_dir=tmp_path)
    rig = None
    try:
        assert seen(context, proc), (tmp_path / "controller_node.log").read_text()
        rig = Rig(context, joint_names=names, command_topic=topic, multi=True)
        assert rig.wait_connected()
        rig.spin(0.5)
        rig.lockstep(200)
        assert len(rig.commands) == 200 and rig.commands[0] == pytest.approx(SAFE, abs=0.003)
        assert rig.estimates[-1].velocity[0] == pytest.approx(-70.0, abs=0.5)  # joints found by their names
    finally:
        if rig is not None:
            rig.close()
        code, _ = interrupt(proc)
    assert code == 0

