"""Three hosts on one machine: Linux network namespaces joined by veth pairs to a
switch (a bridge in its own namespace), for the multi-host tests and `make multihost`.

    host a (10.77.0.1): the simulator     -- its link runs through a relay namespace
    host b (10.77.0.2): controller, trajectory
    host c (10.77.0.3): the recorder

Host a's link passes a relay namespace: normally a kernel bridge joins its two ends
(no added cost); :meth:`Hosts.relay` swaps in the user-space relay (``tests/relay.py``)
for delay and loss, :meth:`Hosts.link` takes the link down and up (a partition).  Every
host uses the shipped Fast DDS profile (``config/dds/fastdds_multihost.xml``, UDP only,
the hosts as initial peers, 0.5 s announcements).  :meth:`Hosts.close` removes
everything it made (processes by pid, relays, namespaces and so their veths and
bridges), also after a failure; names carry the pid, so parallel runs do not meet.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from rosgraph import ROOT, VENV_BIN, Proc, domain_id

PROFILE = ROOT / "config" / "dds" / "fastdds_multihost.xml"
RELAY = Path(__file__).resolve().parent / "relay.py"
ADDRESS = {"a": "10.77.0.1", "b": "10.77.0.2", "c": "10.77.0.3"}


class Unavailable(RuntimeError):
    """Namespaces cannot be made here (not root, no ip, no veth): the tests skip."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    res = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if check and res.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {res.stderr.strip()}")
    return res


def available() -> str | None:
    """None if namespaces can be made here, else why not."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if os.geteuid() != 0:
        return "not root: creating network namespaces needs CAP_SYS_ADMIN"
    probe = f"armprobe{os.getpid() % 100000}"
    res = _ip("netns", "add", probe, check=False)
    if res.returncode != 0:
        return f"cannot create a network namespace: {res.stderr.strip()}"
    try:
        res = _ip(
            "-n", probe, "link", "add", "p0", "type", "veth", "peer", "name", "p1", check=False
        )
        if res.returncode != 0:
            return f"cannot create a veth pair: {res.stderr.strip()}"
    finally:
        _ip("netns", "del", probe, check=False)
    return None


class Hosts:
    def __init__(self, workdir: Path) -> None:
        tag = f"{os.getpid() % 100000}"
        self.ns = {h: f"arm{tag}{h}" for h in ("a", "b", "c", "sw", "r")}
        self.workdir = workdir
        self.procs: list[Proc] = []
        self.relay_proc: Proc | None = None
        self.made: list[str] = []
        self.profile = workdir / "fastdds_multihost.xml"

    # ---------------------------------------------------------------- build up
    def __enter__(self) -> Hosts:
        why = available()
        if why is not None:
            raise Unavailable(why)
        try:
            self._build()
        except Exception:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _build(self) -> None:
        for ns in self.ns.values():
            _ip("netns", "add", ns)
            self.made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        sw, r = self.ns["sw"], self.ns["r"]
        _ip("-n", sw, "link", "add", "br0", "type", "bridge")
        _ip("-n", sw, "link", "set", "br0", "up")
        _ip("-n", r, "link", "add", "br0", "type", "bridge")
        _ip("-n", r, "link", "set", "br0", "up")
        # b and c straight to the switch; a through the relay namespace
        for h in ("b", "c"):
            self._veth(self.ns[h], "eth0", sw, f"p{h}", master="br0")
        self._veth(self.ns["a"], "eth0", r, "ra", master="br0")
        self._veth(r, "rs", sw, "pr", master="br0", first_master="br0")
        for h in ("a", "b", "c"):
            ns = self.ns[h]
            _ip("-n", ns, "addr", "add", f"{ADDRESS[h]}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")
        text = PROFILE.read_text()
        for i, h in enumerate(("a", "b", "c"), start=1):
            text = text.replace(f"PEER_{i}", ADDRESS[h])
        self.profile.write_text(text)

    def _veth(self, ns1, if1, ns2, if2, master=None, first_master=None) -> None:
        tmp1, tmp2 = f"t{os.getpid() % 10000}x", f"t{os.getpid() % 10000}y"
        _ip("link", "add", tmp1, "type", "veth", "peer", "name", tmp2)
        _ip("link", "set", tmp1, "netns", ns1)
        _ip("link", "set", tmp2, "netns", ns2)
        _ip("-n", ns1, "link", "set", tmp1, "name", if1)
        _ip("-n", ns2, "link", "set", tmp2, "name", if2)
        if first_master:
            _ip("-n", ns1, "link", "set", if1, "master", first_master)
            _ip("-n", ns1, "link", "set", if1, "up")
        if master:
            _ip("-n", ns2, "link", "set", if2, "master", master)
        _ip("-n", ns2, "link", "set", if2, "up")

    # ------------------------------------------------------------------ use
    def env(self, **extra: str) -> dict[str, str]:
        env = dict(os.environ)
        env.update(
            ROS_DOMAIN_ID=str(domain_id()),
            ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
            # Fast DDS 2.x (Jazzy) reads FASTRTPS_..., 3.x FASTDDS_...: both, so it is used
            FASTRTPS_DEFAULT_PROFILES_FILE=str(self.profile),
            FASTDDS_DEFAULT_PROFILES_FILE=str(self.profile),
            PATH=f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}",
            PYTHONUNBUFFERED="1",
        )
        env.pop("ROS_STATIC_PEERS", None)
        env.update(extra)
        return env

    def run(self, host: str, name: str, *cmd: str, env: dict[str, str] | None = None) -> Proc:
        """Start ``cmd`` on ``host`` (``ip netns exec`` execs it: the pid is the command's)."""
        proc = Proc(
            "ip", "netns", "exec", self.ns[host], *cmd,
            log=self.workdir / f"{name}.log", env=env or self.env(),
        )  # fmt: skip
        self.procs.append(proc)
        return proc

    def link(self, up: bool, own_nic: bool = False) -> None:
        """Host a's link up or down: a partition between the simulator and the rest.  By
        default it is cut on the far side (host a keeps its carrier, as when a switch or
        a cable further on fails); ``own_nic`` takes host a's own link down (no carrier)."""
        dev = "ra" if own_nic else "rs"
        _ip("-n", self.ns["r"], "link", "set", dev, "up" if up else "down")

    def relay(self, delay_ms: float = 0.0, loss: float = 0.0, duration: float = 300.0) -> None:
        """Put the user-space relay on host a's link (delay each way, loss), or, with
        neither, the kernel bridge back."""
        r = self.ns["r"]
        if self.relay_proc is not None:
            self.relay_proc.stop(signal.SIGTERM)
            self.relay_proc = None
        if delay_ms == 0.0 and loss == 0.0:
            for dev in ("ra", "rs"):
                _ip("-n", r, "link", "set", dev, "master", "br0")
            return
        for dev in ("ra", "rs"):
            _ip("-n", r, "link", "set", dev, "nomaster")
            _ip("-n", r, "link", "set", dev, "promisc", "on")
        self.relay_proc = Proc(
            "ip", "netns", "exec", r, sys.executable, str(RELAY), "ra", "rs",
            "--delay-ms", str(delay_ms), "--loss", str(loss), "--duration", str(duration),
            log=self.workdir / f"relay_{delay_ms:g}ms_{loss:g}.log", env=self.env(),
        )  # fmt: skip
        if not self.relay_proc.wait_for("relay ra <-> rs", 10.0):
            raise RuntimeError(f"the relay did not start: {self.relay_proc.text()}")

    # ------------------------------------------------------------- tear down
    def stop_procs(self) -> None:
        for p in reversed(self.procs):
            try:
                if p.p.poll() is None:
                    p.stop()
            except Exception:
                try:
                    p.p.kill()
                except OSError:
                    pass
        self.procs.clear()

    def close(self) -> None:
        """Remove everything this harness made, whatever state it is in."""
        self.stop_procs()
        if self.relay_proc is not None:
            try:
                self.relay_proc.stop(signal.SIGTERM)
            except Exception:
                pass
            self.relay_proc = None
        for ns in reversed(self.made):
            _ip("netns", "del", ns, check=False)
        self.made.clear()
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and any(
            ns in _ip("netns", "list", check=False).stdout for ns in self.ns.values()
        ):
            time.sleep(0.1)

    def leftovers(self) -> list[str]:
        """Namespaces of this harness that still exist (for the clean-up check)."""
        listed = _ip("netns", "list", check=False).stdout
        return [ns for ns in self.ns.values() if ns in listed]
