"""Start the package's executables as ``ros2 run`` would (through the ament index), and stop them.

Used by ``gyropto demo`` (the orchestration that ``launch`` does on a full ROS install) and by the tests.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Callable, Iterable, Mapping

PACKAGE = "gyropto_ros"


def take_signals(signals: Iterable[int], handler) -> dict:
    """Install ``handler`` for each of ``signals``, except a SIGHUP that the process was started to ignore
    (``nohup``: it stays ignored). Returns the previous handlers of the signals taken."""
    ignored_hangup = signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
    return {s: signal.signal(s, handler) for s in signals if not (s == signal.SIGHUP and ignored_hangup)}


def executable(name: str) -> Path:
    """``<prefix>/lib/gyropto_ros/<name>`` through the ament index, exactly as ``ros2 run`` does."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(PACKAGE)
    except PackageNotFoundError as exc:
        raise RuntimeError(
            f"{PACKAGE} is not in the ament index (AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH')}): "
            "use ./run.sh, which builds and sources install/"
        ) from exc
    path = Path(prefix) / "lib" / PACKAGE / name
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise RuntimeError(f"{path} is not an executable of {PACKAGE}")
    return path


def ros_arguments(params: Mapping[str, object] | None = None, params_files: Iterable[str | Path] = (),
                  remaps: Mapping[str, str] | None = None) -> list[str]:
    """``--ros-args -r from:=to ... --params-file F ... -p name:=value ...`` (values in YAML syntax; remap
    ``__ns`` to move the node to another namespace)."""
    args = ["--ros-args"]
    for src, dst in (remaps or {}).items():
        args += ["-r", f"{src}:={dst}"]
    for f in params_files:
        args += ["--params-file", str(f)]
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, str) and value == "":
            text = "''"  # an empty YAML string: `name:=` alone is refused by rcl
        elif isinstance(value, (list, tuple)):
            text = "[" + ", ".join(repr(v) if isinstance(v, str) else str(v) for v in value) + "]"
        else:
            text = str(value)
        args += ["-p", f"{key}:={text}"]
    return args


def start(name: str, *args: str, log_path: Path | None = None, log_dir: Path | None = None,
          env: Mapping[str, str] | None = None) -> subprocess.Popen:
    """Start an executable; its stdout and stderr go to ``log_path`` (appended), to ``log_dir/<name>.log``,
    or to a pipe. ``env``: variables added to this process's environment."""
    if log_path is None and log_dir is not None:
        log_path = Path(log_dir) / f"{name}.log"
    cmd = [str(executable(name)), *args]
    full_env = dict(os.environ, **(env or {}))
    full_env.setdefault("PYTHONUNBUFFERED", "1")
    if log_path is not None:
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, "ab") as out:
            return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=full_env,
                                    start_new_session=True)
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=full_env,
                            start_new_session=True)


def interrupt(proc: subprocess.Popen, timeout: float = 5.0) -> tuple[int | None, float]:
    """SIGINT, then wait up to ``timeout``; returns (exit code, or None if it hung and was killed;
    seconds taken)."""
    t0 = time.monotonic()
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        code = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        code = None
    return code, time.monotonic() - t0


def wait_until(done: Callable[[], bool], timeout: float, spin=None, proc: subprocess.Popen | None = None) -> bool:
    """Wait until ``done()``; True if it came within ``timeout`` [s], False when the timeout passed or ``proc``
    exited first (``done`` is asked once more then). The one way to wait for a condition.

    ``spin``: what delivers the messages meanwhile: an rclpy Node (an executor of its context spins it), an
    executor (``spin_once``), or None (nothing to spin: a short sleep between checks).
    """
    executor, own = spin, False
    if spin is not None and not hasattr(spin, "spin_once"):
        from rclpy.executors import SingleThreadedExecutor

        executor, own = SingleThreadedExecutor(context=spin.context), True
        executor.add_node(spin)
    try:
        deadline = time.monotonic() + timeout
        while not done():
            remaining = deadline - time.monotonic()
            if remaining <= 0 or (proc is not None and proc.poll() is not None):
                return bool(done())
            if executor is None:
                time.sleep(min(0.02, remaining))
            else:
                executor.spin_once(timeout_sec=min(0.05, remaining))
        return True
    finally:
        if own:
            executor.remove_node(spin)
            executor.shutdown()


def wait_for_node(observer, name: str, namespace: str = "/gyropto", timeout: float = 20.0,
                  proc: subprocess.Popen | None = None) -> bool:
    """True once ``observer`` (an rclpy Node) sees ``namespace/name`` in the ROS graph; False on timeout or
    if ``proc`` exits first."""
    return wait_until(lambda: (name, namespace) in observer.get_node_names_and_namespaces(), timeout, observer,
                      proc)
