"""The closed loop as processes: bag_record, controller_node, wave_node and sim_node started as
``ros2 run`` would start them (through the ament index) with the parameters of ``config/``, in lockstep
sim time, watched through ``/clock`` from a small observer node.

``gyropto demo`` runs it; the closed-loop tests drive it (kill and restart a node mid-run, inject bad
input) and read the recorded bag. On a full ROS install ``launch/gyropto.launch.py`` starts the same
nodes.
"""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path
from typing import Mapping

from gyropto_ros.config import config_path
from gyropto_ros.io import contract
from gyropto_ros.io.convert import stamp_seconds
from gyropto_ros.io.processes import interrupt, ros_arguments, start, wait_for_node
from gyropto_ros.parameters import PARAMETER_FILES
# Start order for a lossless recording: the recorder, the controller, then the sim, which waits for the first
# η sample re-sending /clock; once the recorder has that /clock it has discovered the sim's writers, and the
# wave node (whose stream starts the sim) comes last.
ORDER = ("bag_record", "controller_node", "sim_node", "wave_node")


class ClosedLoopError(RuntimeError):
    """A node did not start, exited early, or the run overran its wall-clock limit."""


class ClosedLoop:
    """One closed-loop run in ``out`` (``out/bag``, ``out/logs/<node>.log``).

    ``overrides`` maps a node name to extra ``-p`` parameters; ``nodes`` picks which nodes start with
    :meth:`start` (the others can be started later with :meth:`start_node`). ``namespace`` moves every node
    (``-r __ns:=``); ``clock_topic`` remaps ``/clock`` (``"clock"``: into the namespace, so that two loops run
    side by side on one domain).
    """

    def __init__(self, out: Path, preset: str, seed: int = -1, duration: float = 300.0, dof: int = 4,
                 record: bool = True, overrides: Mapping[str, Mapping[str, object]] | None = None,
                 nodes: tuple[str, ...] = ORDER, namespace: str = contract.DEFAULT_NAMESPACE,
                 clock_topic: str = contract.CLOCK):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock

        from gyropto_ros.io.wait import NodePump

        self.out = Path(out)
        self.bag = self.out / "bag"
        self.logs = self.out / "logs"
        if record and self.bag.exists():
            raise ClosedLoopError(f"{self.bag} exists already: choose another output folder")
        self.duration = duration
        self.nodes = tuple(n for n in nodes if record or n != "bag_record")
        self.namespace = "/" + namespace.strip("/")
        self.clock_topic = contract.resolve(clock_topic, self.namespace)
        self.remaps = {"__ns": self.namespace}
        if self.clock_topic != contract.CLOCK:
            self.remaps[contract.CLOCK] = self.clock_topic
        sim_time = {"use_sim_time": True}
        self.params: dict[str, dict[str, object]] = {
            "bag_record": {"output": str(self.bag)},
            "controller_node": dict(sim_time),
            "wave_node": {**sim_time, "preset": preset, "seed": seed},
            "sim_node": {"mode": "lockstep", "duration": duration, "dof": dof},
        }
        for name, extra in (overrides or {}).items():
            self.params.setdefault(name, {}).update(extra)
        self.procs: dict[str, subprocess.Popen] = {}
        self.exit_codes: dict[str, list[tuple[int | None, float]]] = {}
        self.sim_time = 0.0
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self._observer = Node("gyropto_closed_loop", context=self._context)
        self._observer.create_subscription(Clock, self.clock_topic, self._on_clock, contract.CLOCK_QOS)
        self.recorded_clock = 0  # /clock messages in the bag so far (the recorder's diagnostics)
        self._observer.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics,
                                           contract.DIAGNOSTICS_QOS)
        # The observer samples: it sleeps, then takes what is queued (only the newest /clock matters), rather
        # than waking on every /clock and taking CPU from the loop (docs/benchmarks.md).
        self._pump = NodePump(self._observer)

    def _on_clock(self, msg) -> None:
        self.sim_time = stamp_seconds(msg.clock)

    def _on_diagnostics(self, msg) -> None:
        for s in msg.status:
            if s.name == f"{self.namespace}/bag_record":
                for kv in s.values:
                    if kv.key == self.clock_topic:
                        self.recorded_clock = int(kv.value)

    # ---- processes -----------------------------------------------------------------------------------
    def start(self, wall_timeout: float = 60.0) -> ClosedLoop:
        for name in self.nodes:
            if name == "wave_node" and "sim_node" in self.procs:
                self._wait_until_the_recorder_has_the_sim(wall_timeout)
            self.start_node(name)
        return self

    def _wait_until_the_recorder_has_the_sim(self, wall_timeout: float) -> None:
        deadline = time.monotonic() + wall_timeout
        while "bag_record" in self.procs and self.recorded_clock == 0:
            if time.monotonic() > deadline:
                raise ClosedLoopError(f"bag_record never recorded the sim's /clock: see {self.log('bag_record')}")
            self.check_alive()
            self.spin(0.1)
        settle = time.monotonic() + 0.5  # the sim's other endpoints, discovered in the same exchange
        while time.monotonic() < settle:
            self.spin(0.05)

    def start_node(self, name: str, wait: bool = True) -> subprocess.Popen:
        files = [config_path(PARAMETER_FILES[name])] if name in PARAMETER_FILES else []
        proc = start(name, *ros_arguments(self.params.get(name), files, self.remaps),
                     log_path=self.logs / f"{name}.log")
        self.procs[name] = proc
        if wait:
            ok = wait_for_node(self._observer, name, namespace=self.namespace, proc=proc)  # spins the observer
            if not ok:
                raise ClosedLoopError(f"{name} did not start: see {self.log(name)}")
        return proc

    def kill_node(self, name: str) -> None:
        """SIGKILL (a crash, a pulled cable): no clean shutdown."""
        proc = self.procs.pop(name)
        proc.send_signal(signal.SIGKILL)
        proc.wait()

    def stop_node(self, name: str, timeout: float = 5.0) -> tuple[int | None, float]:
        """SIGINT and wait; returns (exit code or None if it hung, seconds)."""
        result = interrupt(self.procs.pop(name), timeout=timeout)
        self.exit_codes.setdefault(name, []).append(result)
        return result

    def log(self, name: str) -> Path:
        return self.logs / f"{name}.log"

    # ---- running ---------------------------------------------------------------------------------------
    def spin(self, seconds: float = 0.1) -> None:
        """Let ``seconds`` [s wall] pass, then take everything queued for the observer (/clock, diagnostics)."""
        time.sleep(seconds)
        self._pump.spin_once(0.0)

    def check_alive(self, allow_exit: tuple[str, ...] = ("sim_node",)) -> None:
        for name, proc in self.procs.items():
            if proc.poll() is not None and name not in allow_exit:
                raise ClosedLoopError(f"{name} exited with code {proc.returncode}: see {self.log(name)}")

    def wait_sim_time(self, t: float, wall_timeout: float, progress=None) -> bool:
        """Spin until the sim's /clock reaches ``t`` [s] (True), or the sim exits / the timeout passes. Samples
        every 20 ms wall: at 5× real time that is 0.1 s of sim time past ``t`` at most."""
        deadline = time.monotonic() + wall_timeout
        while self.sim_time < t:
            if time.monotonic() > deadline or self.procs["sim_node"].poll() is not None:
                return False
            self.check_alive()
            self.spin(0.02)
            if progress is not None:
                progress(self.sim_time)
        return True

    def wait_sim_exit(self, wall_timeout: float, progress=None) -> int:
        """Spin until sim_node exits after its duration; its exit code. Raises on overrun or a crash."""
        deadline = time.monotonic() + wall_timeout
        sim = self.procs["sim_node"]
        while sim.poll() is None:
            if time.monotonic() > deadline:
                raise ClosedLoopError(f"wall-clock limit of {wall_timeout:g} s reached at sim time "
                                      f"{self.sim_time:.1f} s")
            self.check_alive()
            self.spin(0.1)
            if progress is not None:
                progress(self.sim_time)
        code = sim.returncode
        self.exit_codes.setdefault("sim_node", []).append((code, 0.0))
        del self.procs["sim_node"]
        return code

    def stop(self, timeout: float = 5.0) -> dict[str, tuple[int | None, float]]:
        """SIGINT to every node still running (the recorder last, so it takes the final messages); each
        one's (exit code, seconds)."""
        results = {}
        for name in ("controller_node", "wave_node", "sim_node", "bag_record"):
            if name in self.procs:
                results[name] = self.stop_node(name, timeout)
        return results

    def close(self) -> None:
        for name in list(self.procs):
            self.stop_node(name)
        self._pump.destroy()
        self._observer.destroy_node()
        if self._context.ok():
            import rclpy

            rclpy.shutdown(context=self._context)

    def __enter__(self) -> ClosedLoop:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
