"""Plumbing every node shares: ``main`` with clean start-up failure and shutdown, parameter
declaration with validation errors that name the parameter, and diagnostics messages."""

from __future__ import annotations

import faulthandler
import math
import os
import shlex
import shutil
import signal
import subprocess
import sys
import traceback
from pathlib import Path
from typing import Any, Callable, Mapping

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from gyropto_ros.config import ConfigError, config_path
from gyropto_ros.io.stop import StopRequest, StopRequested
from gyropto_ros.parameters import Param, by_name

RCLError = _rclpy.RCLError
EXIT_ERROR = 1
EXIT_BAD_PARAMETERS = 2
EXIT_DEADLINE = 10.0  # [s] wall: the longest a node's teardown may take after its close (then: stacks, exit 1)
INT64_MAX = 2**63 - 1


def run_node(factory: Callable[[], Node], args=None, spin: Callable[[Node, StopRequest], None] | None = None
             ) -> int:
    """rclpy.init → build the node → ``spin(node, stop)`` → an orderly exit, in that order on every path.

    SIGINT, SIGTERM and SIGHUP are taken from rclpy (``io.stop.StopRequest``): they end the spin between callbacks,
    then the node's ``close(reason)`` runs (the controller commands the safe c_c and waits for it to be
    acknowledged), the node is destroyed and only then the context shut down. A ConfigError while building
    the node, or malformed ROS arguments, is a refusal to start: the message goes to stderr and the exit code
    is 2. A signal exits 0. An exception anywhere else (a callback's bug) is reported in one line naming where
    it was raised, the node still closes, and the exit code is 1. A crash in native code prints the Python
    stack of every thread to stderr (faulthandler) before the process dies, and so does a teardown (destroying
    the node, shutting the context down) that takes longer than ``EXIT_DEADLINE``, which then exits 1."""
    faulthandler.enable()
    use_package_middleware_profile()
    stop = StopRequest()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:  # malformed --ros-args (rcl says which)
        print(f"[FATAL] {exc}", file=sys.stderr, flush=True)
        stop.close()
        return EXIT_BAD_PARAMETERS
    stop.attach(rclpy.get_default_context())
    node = None
    code, reason = 0, "exit"
    try:
        node = factory()
        (spin or _spin_node)(node, stop)
    except ConfigError as exc:
        print(f"[FATAL] {exc}", file=sys.stderr, flush=True)
        code, reason = EXIT_BAD_PARAMETERS, "bad parameters"
    except StopRequested as exc:
        reason = str(exc)
    except (KeyboardInterrupt, ExternalShutdownException):
        reason = "shutdown"
    except Exception as exc:  # noqa: BLE001 - any bug: report it once, then leave as safely as on a signal
        code, reason = EXIT_ERROR, f"{type(exc).__name__} at {_where(exc)}"
        text = f"stopping on {type(exc).__name__}: {exc} (raised at {_where(exc)})"
        if node is not None:
            node.get_logger().error(text)
        else:
            print(f"[FATAL] {text}", file=sys.stderr, flush=True)
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                try:
                    close(reason)
                except Exception as exc:  # noqa: BLE001 - the node must still be destroyed
                    node.get_logger().error(f"close: {type(exc).__name__}: {exc} (raised at {_where(exc)})")
                    code = code or EXIT_ERROR
        # The node has said its last word (the controller's safe c_c is delivered). Tearing down its endpoints
        # and the context must not keep the process alive: past EXIT_DEADLINE, faulthandler writes every
        # thread's stack to stderr and exits 1.
        faulthandler.dump_traceback_later(EXIT_DEADLINE, exit=True)
        native = _native_stacks_later(0.5 * EXIT_DEADLINE)
        try:
            if node is not None:
                node.destroy_node()
            stop.close(restore=False)
            if rclpy.ok():
                rclpy.shutdown()
        finally:
            faulthandler.cancel_dump_traceback_later()
            _cancel(native)
    return code


TEARDOWN_GDB = "GYROPTO_TEARDOWN_GDB"  # set (to anything) and gdb installed: native stacks of a slow teardown
# gdb says nothing of threads coming and going, nor "[Inferior 1 (process N) detached]" once it lets the process
# go: from that instant faulthandler's dump (its deadline passed while gdb held the process) writes to the same
# stderr, and the two would interleave mid-line.
_GDB_QUIET = "-iex 'set print inferior-events off' -iex 'set print thread-events off'"


def _native_stacks_later(after: float):
    """With ``$GYROPTO_TEARDOWN_GDB`` set and gdb on the PATH, a shell that, ``after`` seconds from now, attaches
    gdb to this process and writes every thread's native stack to its stderr (faulthandler's dump has only the
    Python frames: a hang inside the middleware shows as the one Python call that entered it). None otherwise.
    A development aid for the tests and the exit drill: off unless asked for."""
    gdb = shutil.which("gdb") if os.environ.get(TEARDOWN_GDB) else None
    if gdb is None:
        return None
    script = (f"sleep {after:.3f}; echo '[teardown] still running after {after:g} s: native stacks (gdb)' >&2; "
              f"exec {shlex.quote(gdb)} -p {os.getpid()} -batch -nx {_GDB_QUIET} -ex 'thread apply all bt' "
              "</dev/null >&2")
    try:
        return subprocess.Popen(["/bin/sh", "-c", script], stdout=sys.stderr.fileno(), stderr=sys.stderr.fileno(),
                                start_new_session=True)
    except OSError:
        return None


def _cancel(proc) -> None:
    """Stop the shell of ``_native_stacks_later`` (and its sleep) if gdb has not started yet; let a running gdb
    finish its dump."""
    if proc is None or proc.poll() is not None:
        return
    try:
        with open(f"/proc/{proc.pid}/comm") as f:
            running_gdb = f.read().strip() == "gdb"
    except OSError:
        running_gdb = False
    if not running_gdb:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except OSError:
            pass
    try:
        proc.wait(timeout=10.0 if running_gdb else 1.0)
    except subprocess.TimeoutExpired:
        pass


def log_at(logger, level: str, text: str) -> None:
    """Log ``text`` at ``level`` ("info", "warning", "error"). rclpy refuses a call site whose severity
    changes between calls (ValueError): one call site per severity."""
    if level == "info":
        logger.info(text)
    elif level == "warning":
        logger.warning(text)
    else:
        logger.error(text)


def destroy_lifecycle_state_machine(node) -> None:
    """Destroy what rclpy's ``LifecycleNode.destroy_node`` leaves behind: its rcl lifecycle state machine, which
    holds the rcl node. Left alone, the node and its DDS participant outlive ``rclpy.shutdown`` until the
    interpreter exits, where Fast DDS's static destructors tear the participant down and now and then crash
    in its shared-memory transport (SIGSEGV at exit; docs/benchmarks.md, "Exit drill")."""
    machine = getattr(node, "_state_machine", None)
    if machine is not None:
        machine.destroy_when_not_in_use()


FASTDDS_PROFILES = "FASTRTPS_DEFAULT_PROFILES_FILE"


def use_package_middleware_profile() -> None:
    """With Fast DDS (the Jazzy default) and no profile of the user's, load config/fastdds_profiles.xml: its
    writers heartbeat every 100 ms, so a delivery is confirmed within that (the default is up to 3 s)."""
    if os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp" or FASTDDS_PROFILES in os.environ:
        return
    try:
        profile = config_path("fastdds_profiles.xml")
    except ConfigError:  # no config folder found: the middleware's defaults
        return
    if profile.is_file():
        os.environ[FASTDDS_PROFILES] = str(profile)


def _spin_node(node: Node, stop: StopRequest) -> None:
    from gyropto_ros.io.wait import node_pump

    node_pump(node, stop=stop).spin()


def _where(exc: BaseException) -> str:
    """``file:line in function`` of the innermost frame that raised ``exc``."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return "unknown"
    f = frames[-1]
    return f"{Path(f.filename).name}:{f.lineno} in {f.name}"


def declare(node: Node, defaults: Mapping[str, Any], schema: tuple[Param, ...] = ()) -> dict[str, Any]:
    """Declare each parameter with its default (overridden by --params-file / -p) and, when ``schema`` describes
    it, its ParameterDescriptor (description with the unit, range, read-only unless dynamic); return the values.
    A value of the wrong type or out of range is a ConfigError naming the parameter and the range."""
    described = by_name(schema)
    where = f"parameters of {node.get_fully_qualified_name()}"
    values = {}
    for name, default in defaults.items():
        p = described.get(name)
        try:
            node.declare_parameter(name, default, descriptor(p, default) if p else ParameterDescriptor())
            values[name] = node.get_parameter(name).value
        except Exception as exc:  # out of the descriptor's range, a type mismatch, ...
            override = getattr(node, "_parameter_overrides", {}).get(name)  # rclpy keeps the -p/--params-file values
            if p is not None and override is not None:
                p.check(override.value, where)  # our words for it (name, value, range) if it is out of range
            raise ConfigError(f"parameter '{name}' of node {node.get_fully_qualified_name()}: {exc}") from exc
        if p is not None:
            p.check(values[name], where)
    return values


def descriptor(p: Param, default: Any) -> ParameterDescriptor:
    """The ROS ParameterDescriptor of schema entry ``p`` for a parameter whose default is ``default``."""
    text = p.description + (f" [{p.unit}]" if p.unit else "")
    d = ParameterDescriptor(description=text, read_only=not p.dynamic)
    if p.choices:
        d.additional_constraints = "one of: " + ", ".join(p.choices)
    elif p.items:
        d.additional_constraints = f"{p.items} entries" + (f", each {p.range_text()}" if p.range_text() else "")
    elif isinstance(default, bool) or not isinstance(default, (int, float)):
        pass
    elif isinstance(default, int):
        lo = (int(p.gt) + 1 if p.gt is not None else int(p.ge)) if p.lower is not None else -INT64_MAX
        hi = (int(p.lt) - 1 if p.lt is not None else int(p.le)) if p.upper is not None else INT64_MAX
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    elif p.lower is not None or p.upper is not None:
        lo = -math.inf if p.lower is None else float(p.lower)
        hi = math.inf if p.upper is None else float(p.upper)
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
        if p.gt is not None or p.lt is not None:
            d.additional_constraints = f"{p.range_text()} (the range's ends excluded where it says so)"
    return d


def status(name: str, level: int, message: str, values: Mapping[str, Any] | None = None,
           hardware_id: str = "gyropto") -> DiagnosticStatus:
    """One DiagnosticStatus; levels are DiagnosticStatus.OK / WARN / ERROR / STALE (``node_status`` for a
    node's own)."""
    s = DiagnosticStatus()
    s.level = bytes([level]) if isinstance(level, int) else level
    s.name = name
    s.message = message
    s.hardware_id = hardware_id
    s.values = [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
    return s


def node_status(node: Node, level: int, message: str, values: Mapping[str, Any] | None = None
                ) -> DiagnosticStatus:
    """A node's DiagnosticStatus: named by the node's fully qualified name, ``hardware_id`` = the device = the
    node's namespace (``gyropto``, ``rig1``: one device per namespace)."""
    return status(node.get_fully_qualified_name(), level, message, values,
                  hardware_id=node.get_namespace().strip("/") or "gyropto")


def publish_status(node: Node, publisher, level: int, message: str, values: Mapping[str, Any] | None = None
                   ) -> None:
    """Publish the node's status on /diagnostics, stamped by the node's clock."""
    publisher.publish(diagnostic_array(node.get_clock().now().to_msg(), [node_status(node, level, message, values)]))


def diagnostic_array(stamp, statuses) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg
