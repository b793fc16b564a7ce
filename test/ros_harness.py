"""Start the package's executables as ``ros2 run`` would, and watch them from a test node.

Thin test-side wrapper of ``gyropto_ros.io.processes`` (one implementation for tests and ``gyropto demo``).
"""

from __future__ import annotations

from pathlib import Path

from gyropto_ros.io.processes import PACKAGE, executable, interrupt, ros_arguments, wait_for_node
from gyropto_ros.io.processes import start as _start

__all__ = ["PACKAGE", "executable", "interrupt", "ros_arguments", "start", "wait_for_node"]


def start(name: str, *args: str, log_dir: Path | None = None, env: dict | None = None):
    """Start an executable; output to ``log_dir/<name>.log`` when given, else to a pipe."""
    return _start(name, *args, log_path=(log_dir / f"{name}.log") if log_dir is not None else None, env=env)
