"""Plumbing every node shares: ``main`` with clean start-up failure and shutdown, parameter
declaration with validation errors that name the parameter, and diagnostics messages."""

from __future__ import annotations

import faulthandler
import sys
from typing import Any, Callable, Mapping

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from gyropto_ros.config import ConfigError

EXIT_BAD_PARAMETERS = 2


def run_node(factory: Callable[[], Node], args=None, spin: Callable[[Node], None] | None = None) -> int:
    """rclpy.init → build the node → spin → clean shutdown. A ConfigError while building the node is a
    refusal to start: its message goes to stderr and the exit code is 2. SIGINT exits 0. A crash in native
    code prints the Python stack of every thread to stderr (faulthandler) before the process dies."""
    faulthandler.enable()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        (spin or rclpy.spin)(node)
    except ConfigError as exc:
        print(f"[FATAL] {exc}", file=sys.stderr, flush=True)
        code = EXIT_BAD_PARAMETERS
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


def declare(node: Node, defaults: Mapping[str, Any]) -> dict[str, Any]:
    """Declare each parameter with its default (overridden by --params-file / -p) and return the
    values. Type mismatches raise ConfigError naming the parameter."""
    values = {}
    for name, default in defaults.items():
        try:
            node.declare_parameter(name, default)
            values[name] = node.get_parameter(name).value
        except Exception as exc:  # InvalidParameterTypeException and friends
            raise ConfigError(f"parameter '{name}' of node {node.get_name()}: {exc}") from exc
    return values


def status(name: str, level: int, message: str, values: Mapping[str, Any] | None = None,
           hardware_id: str = "gyropto") -> DiagnosticStatus:
    """One DiagnosticStatus; levels are DiagnosticStatus.OK / WARN / ERROR / STALE."""
    s = DiagnosticStatus()
    s.level = bytes([level]) if isinstance(level, int) else level
    s.name = name
    s.message = message
    s.hardware_id = hardware_id
    s.values = [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
    return s


def diagnostic_array(stamp, statuses) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg
