"""run_node's exit is bounded: a teardown that hangs after the node's close (destroying the node, shutting
the context down) ends in every thread's stack on stderr and exit code 1, not in a process that never exits."""

import os
import re
import shutil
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


def hang_and_interrupt(tmp_path, env=None):
    """Start the hanging node, SIGINT it once it is ready: (exit code, seconds from the signal, its log)."""
    log = tmp_path / "hangs.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-c", HANGING], stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True, env=env)
    try:
        assert wait_until(lambda: "ready" in log.read_text(), 30.0, proc=proc), log.read_text()
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30.0)
        return code, time.monotonic() - t0, log.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.skipif(shutil.which("gdb") is None, reason="gdb is not installed")
def test_with_gdb_asked_for_a_hanging_teardown_also_writes_the_native_stacks(tmp_path):
    from gyropto_ros.io import node_support

    code, seconds, text = hang_and_interrupt(tmp_path, {**os.environ, node_support.TEARDOWN_GDB: "1"})
    assert code == 1, (code, text)
    assert "[teardown] still running after 0.5 s: native stacks (gdb)" in text, text
    assert "Thread 1 " in text and "#0 " in text, text  # gdb's backtrace of every thread
    assert "Timeout (0:00:01)!" in text and "in destroy_node" in text, text  # and faulthandler's, as without
    # whole lines: gdb writes nothing once it has let the process go, when faulthandler's dump starts
    assert re.search(r'^  File ".*node_support\.py", line \d+ in run_node$', text, re.MULTILINE), text


def test_a_hanging_teardown_ends_in_the_stacks_and_exit_1(tmp_path):
    from gyropto_ros.io import node_support

    env = {k: v for k, v in os.environ.items() if k != node_support.TEARDOWN_GDB}
    code, seconds, text = hang_and_interrupt(tmp_path, env)
    assert "closed: SIGINT" in text, text  # the close ran first (the controller's safe c_c)
    assert code == 1, (code, text)
    assert 1.0 <= seconds < 20.0, seconds  # the deadline, not the 60 s sleep
    assert "Timeout (0:00:01)!" in text and "in destroy_node" in text, text  # faulthandler's dump, with the frame
    assert "native stacks" not in text, text  # gdb only when asked for
