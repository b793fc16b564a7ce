"""Every way controller_node can stop leaves the coupling at the safe c_c, delivered: SIGINT, SIGTERM, a launch
going down (SIGINT, then SIGTERM while it is still closing), a lifecycle shutdown, an exception in a callback,
and a lifecycle deactivate. Counted from another process (this one): 10 of 10 per kind, each after the law
had moved the command away from the safe value. Ten controllers at a time, each in its own namespace."""

from __future__ import annotations

import math
import re
import signal
import subprocess
import sys
import threading
import time
import warnings

import pytest

from gyropto_ros.control import load_controller_config
from gyropto_ros.io import contract
from gyropto_ros.io.convert import nanoseconds, set_stamp
from gyropto_ros.io.processes import ros_arguments, wait_until

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SAFE = load_controller_config().coupling_cc_safe
MOVED = SAFE - 0.004  # the law has acted: the command is this far below the safe value
EXITS = 10  # one wave; the 300-exit drill (scripts/exit_drill.py) and the flake hunt give the statistics
WAVE = 10  # controllers started together
RATE = 100.0  # [Hz] joint_states per controller
# the controller run by `python -c`, so that a callback can be made to raise (after the law moved)
MAIN = """
import sys
from gyropto_ros import controller_node
from gyropto_ros.control import controller
if sys.argv[1] == "raise":
    real, moved = controller.Controller.on_measurement, []
    def on_measurement(self, *args, **kwargs):
        out = real(self, *args, **kwargs)
        if out.coupling_cc < self.config.coupling_cc_safe - 0.004:
            moved.append(1)
            if len(moved) > 20:
                raise RuntimeError("a bug in a callback")
        return out
    controller.Controller.on_measurement = on_measurement
sys.exit(controller_node.main(sys.argv[2:]))
"""


class Feeder:
    """A spinning device on ``joint_states`` of each namespace; keeps each namespace's commands (time, c_c)."""

    def __init__(self, context, namespaces):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        self.node = Node("exit_feeder", context=context)
        self.JointState = JointState
        self.pubs = {ns: self.node.create_publisher(JointState, f"/{ns}/{contract.JOINT_STATES}",
                                                    contract.MEASUREMENT_PUBLISH) for ns in namespaces}
        self.commands = {ns: [] for ns in namespaces}
        self.lock = threading.Lock()
        for ns in namespaces:
            self.node.create_subscription(Float64, f"/{ns}/{contract.CC_COMMAND}",
                                          lambda m, ns=ns: self._on_command(ns, m.data), contract.COMMAND)
        self.k = 0
        self.node.create_timer(1.0 / RATE, self._tick)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin)
        self.thread.start()

    def _spin(self):
        while self.running:
            self.executor.spin_once(timeout_sec=0.02)

    def _on_command(self, ns, value):
        with self.lock:
            self.commands[ns].append((time.monotonic(), value))

    def _tick(self):
        t = self.k / RATE
        self.k += 1
        q = 2 * math.pi / 4096
        msg = self.JointState(name=list(contract.JOINT_NAMES))
        set_stamp(msg.header.stamp, nanoseconds(t))
        angles = [0.01, 0.02, -70.8 * t / 22.54, -70.8 * t, -69.8 * t]
        msg.position = [(round(a / q) * q + math.pi) % (2 * math.pi) - math.pi for a in angles]
        for pub in self.pubs.values():
            pub.publish(msg)

    def moved(self, ns) -> bool:
        with self.lock:
            return any(cc < MOVED for _, cc in self.commands[ns])

    def last_after(self, ns, t):
        with self.lock:
            after = [cc for when, cc in self.commands[ns] if when >= t]
        return after[-1] if after else None

    def close(self):
        self.running = False
        self.thread.join()
        self.executor.shutdown()
        self.node.destroy_node()


# The one teardown hang known (docs/rig.md, "The teardown hang"): Fast DDS's participant deletion deadlocks
# against a discovery callback in flight, after the safe c_c was acknowledged; run_node's exit deadline then dumps
# the stacks and exits 1. Recognised by all of: the acknowledgement, the deadline's dump with the main thread
# (printed last) inside the destruction of the rcl node or context, and, where gdb gave native stacks, a thread
# in DomainParticipant::set_listener.
_DEADLINE_DUMP = re.compile(r"^Timeout \(\d+:\d\d:\d\d\)!$", re.MULTILINE)
_TEARDOWN_CALLS = ("in destroy_lifecycle_state_machine", "in destroy_node", "in shutdown", "in try_shutdown")


def middleware_teardown_deadlock(log: str) -> bool:
    dump = _DEADLINE_DUMP.split(log, maxsplit=1)
    if len(dump) != 2 or not re.search(r"safe c_c \S+ N m s commanded, acknowledged by [1-9]", dump[0]):
        return False
    main_thread = dump[1].rsplit("\nThread 0x", 1)[-1].splitlines()
    innermost = main_thread[1] if len(main_thread) > 1 else ""
    if not innermost.rstrip().endswith(_TEARDOWN_CALLS):
        return False
    native = dump[0].split("[teardown] still running after", 1)
    return len(native) == 1 or "DomainParticipant::set_listener" in native[1]


def test_the_middleware_deadlock_is_told_apart_from_other_exits():
    acked = "[INFO] [1.0] [c]: exit (SIGINT): safe c_c 0.052 N m s commanded, acknowledged by 1 subscriber(s)\n"
    native = ("[teardown] still running after 5 s: native stacks (gdb)\nThread 1 (LWP 7):\n"
              "#3  eprosima::fastdds::dds::DomainParticipant::set_listener(...)\n#8  rcl_node_fini ()\n")
    dump = ("Timeout (0:00:10)!\nThread 0x00007f6f457fe6c0 (most recent call first):\n"
            '  File "gyropto_ros/io/stop.py", line 80 in _relay_signals\n\n'
            "Thread 0x00007f6f563ff4c0 (most recent call first):\n"
            '  File "gyropto_ros/io/node_support.py", line 163 in destroy_lifecycle_state_machine\n'
            '  File "gyropto_ros/io/node_support.py", line 94 in run_node\n')
    assert middleware_teardown_deadlock(acked + native + dump)
    assert middleware_teardown_deadlock(acked + dump)  # no gdb: the Python frames alone
    assert not middleware_teardown_deadlock(native + dump)  # the safe c_c was not acknowledged
    assert not middleware_teardown_deadlock(acked.replace("by 1", "by 0") + dump)
    assert not middleware_teardown_deadlock(acked + native.replace("DomainParticipant::set_listener", "f") + dump)
    assert not middleware_teardown_deadlock(acked + dump.replace("destroy_lifecycle_state_machine", "close"))
    assert not middleware_teardown_deadlock(acked + native)  # no deadline dump: exit 1 for another reason


def start_controller(ns, log, inject=""):
    args = ["--ros-args", "-r", f"__ns:=/{ns}", *ros_arguments({})[1:]]
    return subprocess.Popen([sys.executable, "-c", MAIN, inject or "plain", *args], stdout=open(log, "wb"),
                            stderr=subprocess.STDOUT, start_new_session=True)


def call_shutdown(node, ns):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    client = node.create_client(ChangeState, f"/{ns}/controller_node/change_state")
    assert client.wait_for_service(timeout_sec=10.0)
    request = ChangeState.Request()
    request.transition.id = Transition.TRANSITION_ACTIVE_SHUTDOWN
    return client.call_async(request)


@pytest.mark.parametrize("kind", ["SIGINT", "SIGTERM", "launch going down", "lifecycle shutdown",
                                  "exception in a callback"])
def test_every_exit_delivers_the_safe_cc_10_of_10(kind, ros_context, tmp_path):
    from gyropto_ros.io.node_support import EXIT_ERROR

    delivered, problems, deadlocks = 0, [], []
    for wave in range(EXITS // WAVE):
        namespaces = [f"exit_{wave}_{i}" for i in range(WAVE)]
        feeder = Feeder(ros_context, namespaces)
        procs = {ns: start_controller(ns, tmp_path / f"{ns}.log", "raise" if kind.startswith("exception") else "")
                 for ns in namespaces}
        futures = {}
        try:
            moved = wait_until(lambda f=feeder, n=namespaces: all(f.moved(ns) for ns in n), 60.0)
            assert moved or kind.startswith("exception"), [(ns, feeder.moved(ns)) for ns in namespaces]
            t_action = time.monotonic()
            for ns, proc in procs.items():
                if kind == "SIGINT":
                    proc.send_signal(signal.SIGINT)
                elif kind == "SIGTERM":
                    proc.send_signal(signal.SIGTERM)
                elif kind == "launch going down":
                    proc.send_signal(signal.SIGINT)
                elif kind == "lifecycle shutdown":
                    futures[ns] = call_shutdown(feeder.node, ns)
            if kind == "launch going down":  # an impatient launch: SIGTERM while the nodes are still closing
                time.sleep(0.02)
                for proc in procs.values():
                    proc.send_signal(signal.SIGTERM)
            if kind == "lifecycle shutdown":
                assert wait_until(lambda fs=futures: all(f.done() for f in fs.values()), 20.0)
                assert all(f.result().success for f in futures.values())
                # the safe command was acknowledged before the transition returned; once the feeder has taken
                # it, the finalized nodes are stopped
                wait_until(lambda f=feeder, n=namespaces, t=t_action: all(f.last_after(x, t) == SAFE for x in n), 10.0)
                for proc in procs.values():
                    proc.send_signal(signal.SIGINT)
            if kind.startswith("exception"):  # each raises once its law has moved 20 times: under load that
                # can take a while after the feeder saw its first moved command
                wait_until(lambda ps=procs: all(p.poll() is not None for p in ps.values()), 90.0)
            for ns, proc in procs.items():
                try:
                    code = proc.wait(timeout=20.0)
                except subprocess.TimeoutExpired:
                    # SIGABRT: faulthandler (enabled by run_node) writes every thread's Python stack to the log,
                    # which says where it hangs (no Python frame: past the interpreter's finalization)
                    proc.send_signal(signal.SIGABRT)
                    try:
                        proc.wait(timeout=5.0)
                    except subprocess.TimeoutExpired:
                        pass
                    problems.append((ns, "still running", "moved" if feeder.moved(ns) else "never moved",
                                     (tmp_path / f"{ns}.log").read_text(errors="replace")[-3000:]))
                    continue
                log = (tmp_path / f"{ns}.log").read_text(errors="replace")
                expected = 1 if kind.startswith("exception") else 0
                if kind.startswith("exception"):
                    t_action = 0.0  # the raise happened in the node: its last command counts
                    if "stopping on RuntimeError: a bug in a callback" not in log:
                        problems.append((ns, "no one-line report of the exception", log[-500:]))
                # "acknowledged" means in the feeder's DDS queue: its spinning thread, starved under load, may not
                # have taken it yet (and takes the commands before it first)
                wait_until(lambda f=feeder, n=ns, t=t_action: f.last_after(n, t) == SAFE, 10.0)
                last = feeder.last_after(ns, t_action)
                if last == SAFE and code == expected and "Traceback" not in log:
                    delivered += 1
                elif last == SAFE and code == EXIT_ERROR and middleware_teardown_deadlock(log):
                    delivered += 1  # safe and bounded; the exit code says the teardown failed
                    deadlocks.append(ns)
                else:
                    problems.append((ns, code, last, log[-800:]))
        finally:
            for proc in procs.values():
                if proc.poll() is None:
                    proc.kill()
            feeder.close()
    if deadlocks:
        warnings.warn(f"{kind}: {len(deadlocks)} exit(s) hit the middleware's teardown deadlock after the safe c_c "
                      f"was acknowledged (docs/rig.md): {deadlocks}", stacklevel=1)
    assert delivered == EXITS and not problems, (delivered, problems[:3])


def test_a_deactivate_delivers_the_safe_cc_10_of_10_and_activate_resumes(ros_context, tmp_path):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    ns = "exit_lifecycle"
    feeder = Feeder(ros_context, [ns])
    proc = start_controller(ns, tmp_path / "controller.log")
    client = feeder.node.create_client(ChangeState, f"/{ns}/controller_node/change_state")
    delivered = 0
    try:
        assert client.wait_for_service(timeout_sec=20.0)
        for _ in range(EXITS):
            t_active = time.monotonic()
            assert wait_until(lambda t=t_active: any(cc < MOVED for when, cc in feeder.commands[ns] if when > t), 30.0)
            t_action = time.monotonic()
            request = ChangeState.Request()
            request.transition.id = Transition.TRANSITION_DEACTIVATE
            future = client.call_async(request)
            assert wait_until(future.done, 10.0) and future.result().success
            # acknowledged before the transition returned; the feeder's thread takes it when it gets the CPU
            delivered += wait_until(lambda t=t_action: feeder.last_after(ns, t) == SAFE, 10.0)
            request.transition.id = Transition.TRANSITION_ACTIVATE
            future = client.call_async(request)
            assert wait_until(future.done, 10.0) and future.result().success
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20.0) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        feeder.close()
    assert delivered == EXITS, delivered
