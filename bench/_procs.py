"""What the benchmarks share: child processes (started and stopped), CPU time of a process, quantiles, busy
loops, and the bare rclpy ping-pong that every ROS figure is compared with in the same run."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

PING, PONG = "/bench/ping", "/bench/pong"
TICK = os.sysconf("SC_CLK_TCK")
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def one_core() -> None:
    """numpy's BLAS and numba on one thread each (call before they are imported: a bench run as a script)."""
    for var in THREAD_VARIABLES:
        os.environ.setdefault(var, "1")


def ros_environment() -> None:
    """DDS isolated from whatever else runs on the machine, as the tests are: localhost discovery and a
    domain of this run's own (inherited by the children it starts)."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))


def child(script: str, role: str, *extra: str, log: Path) -> subprocess.Popen:
    """``script --role role extra…`` as a child process (a bench script's own roles), output to ``log``."""
    return subprocess.Popen([sys.executable, script, "--role", role, *extra], stdout=open(log, "ab"),
                            stderr=subprocess.STDOUT, start_new_session=True)


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """SIGINT, wait, kill if it hangs."""
    from gyropto_ros.io.processes import interrupt

    interrupt(proc, timeout=timeout)


def cpu_seconds(pid: int) -> float:
    """user + system time of a process [s] (``/proc/<pid>/stat`` fields 14 and 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def quantile(x, q: float) -> float:
    import numpy as np

    return float(np.quantile(x, q)) if len(x) else float("nan")


def busy_loops(n: int) -> list[subprocess.Popen]:
    """``n`` processes that each keep a core busy (stop them with ``kill``)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def _qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def role_pong() -> int:
    """Echo every ping (the other end of ``ping_pong``)."""
    import rclpy
    from std_msgs.msg import Float64

    rclpy.init()
    node = rclpy.create_node("bench_pong")
    pub = node.create_publisher(Float64, PONG, _qos())
    node.create_subscription(Float64, PING, pub.publish, _qos())
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    return 0


def ping_pong(n: int, logs: Path) -> dict:
    """Round trips of a Float64 between this process and a pong process [per s, and RTT quantiles]."""
    import numpy as np
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64

    pong = subprocess.Popen([sys.executable, __file__, "pong"], stdout=open(logs / "pong.log", "ab"),
                            stderr=subprocess.STDOUT, start_new_session=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_ping", context=ctx)
    got = []
    pub = node.create_publisher(Float64, PING, _qos())
    node.create_subscription(Float64, PONG, lambda m: got.append(m.data), _qos())
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:  # until the pong answers
            pub.publish(Float64(data=-1.0))
            ex.spin_once(timeout_sec=0.1)
        if not got:
            raise RuntimeError("the pong process never answered")
        for _ in range(20):  # drain the echoes of the start-up pings
            ex.spin_once(timeout_sec=0.01)
        rtt = []
        for i in range(n):
            got.clear()
            t0 = time.perf_counter()
            pub.publish(Float64(data=float(i)))
            while not got:
                ex.spin_once(timeout_sec=1.0)
            rtt.append(time.perf_counter() - t0)
        rtt = np.array(rtt)
        return {"round_trips": n, "rate_hz": float(n / rtt.sum()), "rtt_p50_ms": float(1e3 * np.median(rtt)),
                "rtt_p99_ms": float(1e3 * np.quantile(rtt, 0.99))}
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        stop(pong)


if __name__ == "__main__" and sys.argv[1:] == ["pong"]:
    raise SystemExit(role_pong())
