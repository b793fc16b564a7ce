"""Each executable starts as `ros2 run` would start it, is a live node in the graph, and exits on SIGINT."""

import pytest
from ros_harness import interrupt, start, wait_for_node

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("name", ["sim_node", "controller_node", "wave_node"])
def test_executable_reaches_the_graph_and_exits_cleanly_on_sigint(name, ros_context, tmp_path):
    from rclpy.node import Node

    observer = Node("observer_" + name, context=ros_context)
    proc = start(name, log_dir=tmp_path)
    try:
        seen = wait_for_node(observer, name, proc=proc)
        log = lambda: (tmp_path / f"{name}.log").read_text(errors="replace")  # noqa: E731
        assert seen, f"{name} never appeared in the ROS graph; its log:\n{log()}"
        code, seconds = interrupt(proc, timeout=5.0)
        assert code == 0, f"{name} exit code {code} after SIGINT; log:\n{log()}"
        assert seconds < 5.0
    finally:
        if proc.poll() is None:
            proc.kill()
        observer.destroy_node()
