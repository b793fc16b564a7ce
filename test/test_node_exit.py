"""run_node's exit is bounded: a teardown that hangs after the node's close (destroying the node, shutting
the context down) ends in every thread's stack on stderr and exit code 1, not in a process that never exits."""

import signal
import subprocess
import sys
import time

import pytest

from gyropto_ros.io.processes import wait_until

pytestmark = pytest.mark.ros

HANGING = """
import sys, time
from rclpy.node import Node
from gyropto_ros.io import node_support

node_support.EXIT_DEADLINE = 1.0

class Hangs(Node):
    def __init__(self):
        super().__init__("hangs_on_destroy")
        print("ready", flush=True)

    def close(self, reason):
        print(f"closed: {reason}", flush=True)

    def destroy_node(self):
        time.sleep(60.0)  # a teardown that never ends (as a DDS participant stuck in its threads would)

sys.exit(node_support.run_node(Hangs))
"""


def test_a_hanging_teardown_ends_in_the_stacks_and_exit_1(tmp_path):
    log = tmp_path / "hangs.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-c", HANGING], stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
    try:
        assert wait_until(lambda: "ready" in log.read_text(), 30.0, proc=proc), log.read_text()
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30.0)
        seconds = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    text = log.read_text()
    assert "closed: SIGINT" in text, text  # the close ran first (the controller's safe c_c)
    assert code == 1, (code, text)
    assert 1.0 <= seconds < 20.0, seconds  # the deadline, not the 60 s sleep
    assert "Timeout (0:00:01)!" in text and "in destroy_node" in text, text  # faulthandler's dump, with the frame
