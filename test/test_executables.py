"""Each executable starts as `ros2 run` would start it, is a live node in the graph, and exits cleanly on
SIGINT and SIGTERM (the controller also on SIGHUP, commanding the safe c_c on each): exit code 0, no traceback,
and its node gone from the graph before the process ends."""

import signal
import subprocess
import sys
import time

import pytest

from gyropto_ros.io.processes import start, wait_for_node, wait_until

pytestmark = pytest.mark.ros

NODES = ["sim_node", "controller_node", "wave_node"]


# every node on SIGINT and SIGTERM; the controller also on SIGHUP (a closed terminal or ssh session)
CASES = [(name, signame) for name in NODES for signame in ("SIGINT", "SIGTERM")] + [("controller_node", "SIGHUP")]


@pytest.mark.parametrize(("name", "signame"), CASES)
def test_executable_reaches_the_graph_and_exits_cleanly_on_a_signal(name, signame, ros_context, tmp_path):
    from rclpy.node import Node

    observer = Node("observer_" + name, context=ros_context)
    # the node as a terminal starts it: SIGHUP at its default (a test run under nohup would pass SIG_IGN on)
    hangup = signal.signal(signal.SIGHUP, signal.SIG_DFL)
    try:
        proc = start(name, log_dir=tmp_path)
    finally:
        signal.signal(signal.SIGHUP, hangup)
    try:
        seen = wait_for_node(observer, name, proc=proc)
        log = lambda: (tmp_path / f"{name}.log").read_text(errors="replace")  # noqa: E731
        assert seen, f"{name} never appeared in the ROS graph; its log:\n{log()}"
        t0 = time.monotonic()
        proc.send_signal(getattr(signal, signame))
        try:  # only wait: a SIGINT sent now would be delivered first (pending signals go in number order)
            code = proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            code = None
        seconds = time.monotonic() - t0
        assert code == 0, f"{name} exit code {code} after {signame}; log:\n{log()}"
        assert "Traceback" not in log() and "Fatal Python error" not in log(), log()
        assert seconds < 5.0, seconds
        if name == "controller_node":
            assert f"exit ({signame}): safe c_c" in log(), log()
    finally:
        if proc.poll() is None:
            proc.kill()
        observer.destroy_node()


# main() returns, then the process lingers: its node must already have left the graph (a node left alive
# is torn down by the middleware's static destructors during exit(), where Fast DDS crashed now and then).
# It leaves at once when the departing participant's last messages arrive (0.01 s); when they are lost (most
# likely what failed twice in CI on a loaded 2-core VM: still listed 4 s after) the observer drops it only when
# its lease runs out, Fast DDS's default 20 s. So
# the wait is beyond the lease and the process lingers beyond the wait: a node kept alive until exit() still
# announces itself all that time and fails the test.
LEASE = 20.0  # [s] Fast DDS's default participant lease (config/fastdds_profiles.xml leaves it)
LINGER = f"""
import sys, time, importlib
code = importlib.import_module("gyropto_ros." + sys.argv[1]).main()
print("main returned", code, flush=True)
time.sleep({LEASE + 10.0})
"""


@pytest.mark.parametrize("name", ["controller_node", "wave_node"])
def test_a_stopped_node_leaves_the_graph_before_its_process_exits(name, ros_context):
    from rclpy.node import Node

    from gyropto_ros.io.processes import wait_for_node as wait_in_graph

    observer = Node("linger_observer_" + name, context=ros_context)
    proc = subprocess.Popen([sys.executable, "-c", LINGER, name], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        assert wait_in_graph(observer, name, proc=proc), proc.stdout.read() if proc.poll() is not None else ""
        proc.send_signal(signal.SIGINT)
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("main returned"):
                break
        assert lines and lines[-1].strip() == "main returned 0", "".join(lines)
        wait = LEASE + 5.0
        gone = wait_until(lambda: (name, "/gyropto") not in observer.get_node_names_and_namespaces(), wait)
        assert gone, f"{name} is still in the graph {wait} s after its main() returned"
        assert proc.poll() is None, "the check must run while the process is still alive"
    finally:
        proc.kill()
        proc.wait()
        observer.destroy_node()
