"""What the soak (tools/soak.py) reads of the machine and the graph: the node processes
under bringup, their memory, descriptors and CPU (each thread's too), the hypervisor's
steal time, the machine's floor measured beside the graph, and the simulator's figures
from its /diagnostics."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NODES = ("simulator", "controller", "trajectory", "recorder", "foxglove_bridge")


def children(pid: int) -> dict[str, int]:
    """The node processes under bringup: {node: pid}, by their command line."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid != pid:
            continue
        for arg in cmd[:3]:
            name = Path(arg.decode(errors="replace")).name
            if name in NODES:
                out[name] = int(entry.name)
    return out


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def _stat_cpu_s(stat: Path) -> float:
    """User + system CPU time so far [s] in a /proc ``stat`` file (a process's, a thread's)."""
    fields = stat.read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process so far [s] (/proc/PID/stat)."""
    return _stat_cpu_s(Path(f"/proc/{pid}/stat"))


def thread_cpu_s(pid: int) -> dict[str, float]:
    """CPU time of each thread of a process so far [s], by the thread's kernel name with
    its instance number cut (``dds.shm.49411`` -> ``dds.shm``; threads of one name add up).
    The loop's own threads name themselves (``sim-steps``, ``sim-publish``)."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = re.sub(r"[.\d]+$", "", (task / "comm").read_text().strip()) or "?"
            cpu = _stat_cpu_s(task / "stat")
        except (OSError, IndexError):
            continue  # a thread that ended meanwhile
        out[name] = out.get(name, 0.0) + cpu
    return out


class Figures:
    """The simulator's figures (``status``: its /diagnostics values), read by a node of the
    soak's own, not through the bridge: a client that falls behind there (its messages
    dropped by the bridge) must not blank the rows."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from arm_msgs_py import names
        from arm_msgs_py.ros_qos import TOPIC_QOS

        self.status: dict[str, str] = {}
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("soak_figures", context=self.context)
        self.node.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS, self._on, TOPIC_QOS[names.DIAGNOSTICS]
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.2)
            except Exception:  # the context shut down meanwhile
                return

    def _on(self, msg) -> None:
        for st in msg.status:
            if st.name == "arm/simulator":
                self.status.update({kv.key: kv.value for kv in st.values})

    def close(self) -> None:
        self.context.try_shutdown()
        self.thread.join(timeout=5)


def floor_probe(seconds: float) -> subprocess.Popen:
    """The machine's floor measured beside the graph (bench/floor.py: a bare SCHED_FIFO
    loop at the stepping thread's priority that wakes every 1 ms and does nothing), over
    the next row's interval: a minute in which it is late too is the machine's."""
    return subprocess.Popen(
        [sys.executable, str(ROOT / "bench" / "floor.py"), f"{seconds:.3f}"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip


def floor_result(probe: subprocess.Popen) -> dict:
    try:
        out, _ = probe.communicate(timeout=30)
        return json.loads(out)
    except (subprocess.TimeoutExpired, ValueError):
        probe.kill()
        return {"late_pct": float("nan"), "p99_us": float("nan"), "worst_us": float("nan")}


def steal_s() -> float:
    """CPU time the hypervisor took from this VM so far, all CPUs [s] (/proc/stat)."""
    fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
    return int(fields[8]) / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0


def fds(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))
