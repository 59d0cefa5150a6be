"""Helpers for multi-process ROS tests: an own ROS_DOMAIN_ID, bounded waits, own pids only."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "config" / "scenarios"  # the shipped scenarios (the README's commands)
FIXTURES = ROOT / "tests" / "fixtures"  # the tests' own copies: the demo can be retuned
VENV_BIN = Path(sys.executable).parent


_DOMAIN: list[int] = []  # this run's domain, once chosen


def domain_in_use(domain: int, participants: int = 4) -> bool:
    """Whether a DDS participant on this machine is on ``domain``: RTPS gives the i-th
    participant of domain d the metatraffic unicast port 7410 + 250 d + 2 i, which it
    binds alone (the first ``participants`` of them are probed)."""
    import socket

    for i in range(participants):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("0.0.0.0", 7410 + 250 * domain + 2 * i))
            except OSError:
                return True
    return False


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now (for a bridge's WebSocket)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def domain_id() -> int:
    """A ROS_DOMAIN_ID for this test run (1-200): from the pid, so parallel runs differ,
    and the next one up that no participant on this machine uses (probed once, before
    this run's own participants exist; the same id for the whole run)."""
    if not _DOMAIN:
        start = os.getpid() % 200
        free = [1 + (start + k) % 200 for k in range(200)]
        _DOMAIN.append(next((d for d in free if not domain_in_use(d)), 1 + start))
    return _DOMAIN[0]


PACKAGES = ("arm_msgs_py", "arm_sim", "arm_control", "arm_bringup")
_INSTALL_CHECKED: list[str] = []


def stale_install() -> list[str]:
    """The modules of src/ whose installed copy (what ros2 run starts) differs from them,
    or is missing: a graph test would compare the new offline code with an old graph."""
    import sysconfig

    pyver = Path(sysconfig.get_paths()["purelib"]).parent.name  # python3.X
    stale = []
    for pkg in PACKAGES:
        src = ROOT / "src" / pkg / pkg
        dst = ROOT / "install" / pkg / "lib" / pyver / "site-packages" / pkg
        for f in sorted(src.rglob("*.py")):
            g = dst / f.relative_to(src)
            if not g.is_file() or g.read_bytes() != f.read_bytes():
                stale.append(str(f.relative_to(ROOT)))
    return stale


def _require_fresh_install() -> None:
    if _INSTALL_CHECKED:
        return
    stale = stale_install()
    if stale:
        raise RuntimeError(
            f"the installed workspace is older than src/ ({len(stale)} module(s), e.g. "
            f"{stale[0]}): the graph would run the old code; run `make build` first"
        )
    _INSTALL_CHECKED.append("ok")


def ros_env(**extra: str) -> dict[str, str]:
    """The environment of a process of the graph (and a check, once, that the installed
    workspace it runs is the code in src/)."""
    _require_fresh_install()
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env


# how long ``ros2 param`` waits for a node's parameter service: its default (5 s) is for a
# user at a prompt; a real-time graph on a loaded machine can take longer to answer (the
# composed controller with a recorder: 10-34 s on a slow 2-vCPU day), and no answer at all
# is still a failure
PARAM_SERVICE_WAIT_S = 60.0


def ros2(*args: str, timeout: float = 60.0, check: bool = False) -> subprocess.CompletedProcess:
    """``ros2 ...`` (the workspace's stand-in where no real ros2 exists)."""
    if args[:1] == ("param",) and "--timeout" not in args:
        args = (*args, "--timeout", str(PARAM_SERVICE_WAIT_S))
    return subprocess.run(
        ["ros2", *args],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        check=check,
        cwd=ROOT,
    )


def bringup(scenario: str, *args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
    return ros2(
        "run",
        "arm_bringup",
        "bringup",
        str(FIXTURES / f"{scenario}.yaml"),
        "--quiet",
        *args,
        timeout=timeout,
    )


STARTED: list[Proc] = []  # every process the tests started, for the session's last clean-up


class Proc:
    """A node process started by a test; stopped by its own pid only."""

    def __init__(
        self, *cmd: str, log: Path, env: dict[str, str] | None = None, cwd: Path = ROOT
    ) -> None:
        self.log = log
        self._fh = log.open("w")
        self.p = subprocess.Popen(
            list(cmd), env=env or ros_env(), stdout=self._fh, stderr=subprocess.STDOUT, cwd=cwd
        )
        STARTED.append(self)

    def text(self) -> str:
        if not self._fh.closed:
            self._fh.flush()
        return self.log.read_text()

    def wait_for(self, needle: str, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if needle in self.text():
                return True
            if self.p.poll() is not None:
                return needle in self.text()
            time.sleep(0.05)
        return False

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
            try:
                self.p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(timeout=timeout)
        self._fh.close()
        return self.p.returncode


def node(package: str, executable: str, log: Path, *ros_args: str) -> Proc:
    return Proc(
        "ros2",
        "run",
        package,
        executable,
        *(["--ros-args", *ros_args] if ros_args else []),
        log=log,
    )


def stop_all(*procs: Proc | None) -> list[int | None]:
    """Stop every process given (SIGINT, bounded), whatever happens to the others; their codes."""
    codes = []
    for p in procs:
        if p is None:
            codes.append(None)
            continue
        try:
            codes.append(p.stop())
        except Exception:  # keep stopping the rest
            codes.append(None)
    return codes


def scenario_node(
    package: str,
    executable: str,
    tmp_path: Path,
    scenario: str | Path,
    *params: str,
    log: str | None = None,
) -> Proc:
    """``ros2 run package executable --ros-args --params-file scenario -p k:=v ...``
    (``params`` are ``k:=v`` strings, or ``-r`` remaps as ``-r:from:=to``), logged to tmp_path."""
    args: list[str] = ["--params-file", str(scenario)]
    for p in params:
        args += ["-r", p[3:]] if p.startswith("-r:") else ["-p", p]
    return node(package, executable, tmp_path / (log or f"{executable}.log"), *args)


def recorder(
    tmp_path: Path, bag: Path, topics: str | None = "[/joint_states]", wait_for: str = ""
) -> Proc:
    """A recorder writing ``bag`` (only ``topics``; None: every arm topic); with
    ``wait_for`` (``"[/arm/joint_commands]"``) it subscribes to /joint_states, and so lets
    a simulator waiting for it start, only once those topics have a matched writer."""
    args = ["-p", f"output:={bag}"] + (["-p", f"topics:={topics}"] if topics else [])
    args += ["-p", f"wait_for_publishers:={wait_for}"] if wait_for else []
    return node("arm_sim", "recorder", tmp_path / "recorder.log", *args)


def spin_for(node, seconds: float) -> None:
    """Spin an rclpy node for ``seconds`` of wall time."""
    import rclpy

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)


def wait_for_clock(node, t: float, timeout: float, after: bool = False) -> bool:
    """Spin ``node`` until /clock reaches ``t`` [s] of sim time (``after``: ``t`` past
    the first /clock it hears), or ``timeout`` of wall time passes: an event, where a
    sleep would assume the machine's speed."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    now, start = [-1.0], [None]

    def heard(msg) -> None:
        now[0] = msg.clock.sec + msg.clock.nanosec * 1e-9
        if start[0] is None:
            start[0] = now[0]

    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)  # matches any
    sub = node.create_subscription(Clock, "/clock", heard, best_effort)
    try:
        deadline = time.monotonic() + timeout

        def reached() -> bool:
            base = (start[0] if start[0] is not None else math.inf) if after else 0.0
            return now[0] >= base + t

        while not reached() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.01)
        return reached()
    finally:
        node.destroy_subscription(sub)
