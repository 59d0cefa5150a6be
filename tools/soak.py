#!/usr/bin/env python3
"""The soak: the q5 graph in real time at 1 kHz, recorded, with the Foxglove bridge and a
client subscribed to every topic, for a long time (``make soak``: 30 min).

    python tools/soak.py --minutes 30 [--every 60] [--json out.json]

Every ``--every`` seconds it prints one row: the resident memory [MiB] and open file
descriptors of every node process, and the simulator's late ticks and answered share
over that interval (from its /diagnostics, read by the client through the bridge).
At the end: the memory growth of each node after the first row, and whether the
per-interval figures drift (the last third against the first third).  Exit status 0
when it ran to the end with every node alive and the bag valid; the goals (growth
under 5 %, no drift) are printed, not asserted, as make bench does.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

NODES = ("simulator", "controller", "trajectory", "recorder", "foxglove_bridge")


def _children(pid: int) -> dict[str, int]:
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


def _rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def _fds(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def soak(minutes: float, every: float, bag: Path, composed: bool = False) -> dict:
    from foxglove_client import FoxgloveClient

    port = _free_port()
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    log = open(bag.parent / "soak.log", "w")
    seconds = minutes * 60.0
    proc = subprocess.Popen(
        [
            "ros2", "run", "arm_bringup", "bringup",
            str(ROOT / "config/scenarios/q5_obstacle_avoidance.yaml"),
            "--realtime", "--duration", str(seconds + 30.0), "--foxglove", str(port),
            "--record", str(bag), "--timeout", str(seconds + 300.0),
            *(["--composed"] if composed else []),
        ],
        env=env, stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    rows: list[dict] = []
    try:
        client = None
        end = time.monotonic() + 60
        while client is None:
            try:
                client = FoxgloveClient(f"ws://127.0.0.1:{port}")
            except OSError:
                if time.monotonic() > end or proc.poll() is not None:
                    raise
                time.sleep(0.5)
        client.wait_for(lambda: len(client.channels) >= 10, 30.0)
        subs = {t: client.subscribe(t) for t in client.channels}  # everything
        diag_sub = subs.get("/diagnostics")
        status: dict[str, str] = {}
        stop = threading.Event()

        def pump() -> None:  # a client that reads everything, as Foxglove does
            from diagnostic_msgs.msg import DiagnosticArray
            from rclpy.serialization import deserialize_message

            while not stop.is_set():
                client.pump(0.2)
                for sub, _, payload in client.messages:
                    if sub == diag_sub:
                        msg = deserialize_message(payload, DiagnosticArray)
                        for st in msg.status:
                            if st.name == "arm/simulator":
                                status.update({kv.key: kv.value for kv in st.values})
                client.messages.clear()

        reader = threading.Thread(target=pump, daemon=True)
        reader.start()
        t0 = time.monotonic()
        last = {"ticks": 0, "late": 0, "answered": 0.0}
        header = f"{'min':>5} " + " ".join(f"{n[:10]:>10}" for n in NODES)
        print(f"{header}   (RSS MiB)  late ticks  answered  fds", flush=True)
        while time.monotonic() - t0 < seconds:
            time.sleep(max(0.0, t0 + every * (len(rows) + 1) - time.monotonic()))
            if proc.poll() is not None:
                break
            pids = _children(proc.pid)
            if composed:  # the simulator and the controller live in bringup itself
                pids["simulator"] = pids["controller"] = proc.pid
            ticks, late = int(status.get("ticks", 0)), int(status.get("late_ticks", 0))
            answered = float(status.get("answered", 0.0))
            row = {
                "minute": round((time.monotonic() - t0) / 60.0, 2),
                "rss_mib": {n: round(_rss_mib(p), 1) for n, p in pids.items()},
                "fds": {n: _fds(p) for n, p in pids.items()},
                "ticks": ticks - last["ticks"],
                "late_ticks": late - last["late"],
                "answered": answered,
            }
            last = {"ticks": ticks, "late": late, "answered": answered}
            rows.append(row)
            rss = " ".join(f"{row['rss_mib'].get(n, float('nan')):>10.1f}" for n in NODES)
            fds = "/".join(str(row["fds"].get(n, "-")) for n in NODES)
            late_pct = 100.0 * row["late_ticks"] / max(1, row["ticks"])
            print(
                f"{row['minute']:>5.1f} {rss}   {late_pct:9.3f} %  {100 * answered:7.2f} %  {fds}",
                flush=True,
            )
        stop.set()
        reader.join(timeout=5)
        client.close()
        alive = proc.poll() is None
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()
    return {"rows": rows, "alive_to_the_end": alive, "exit": proc.returncode}


def summary(result: dict) -> dict:
    rows = result["rows"]
    out: dict = {"alive_to_the_end": result["alive_to_the_end"], "samples": len(rows)}
    if len(rows) >= 2:
        growth = {}
        for n in rows[0]["rss_mib"]:
            first, final = rows[0]["rss_mib"][n], rows[-1]["rss_mib"].get(n, float("nan"))
            growth[n] = round(100.0 * (final - first) / first, 2)
        out["rss_growth_pct_after_first_sample"] = growth
        out["fds_first_last"] = {
            n: (rows[0]["fds"][n], rows[-1]["fds"].get(n)) for n in rows[0]["fds"]
        }
        k = max(1, len(rows) // 3)
        late = [r["late_ticks"] / max(1, r["ticks"]) for r in rows]
        out["late_pct_first_last_third"] = (
            round(100 * sum(late[:k]) / k, 4),
            round(100 * sum(late[-k:]) / k, 4),
        )
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--every", type=float, default=60.0, help="seconds between rows")
    parser.add_argument("--json", default=None, help="write the rows and the summary here")
    parser.add_argument(
        "--composed", action="store_true", help="the controller in the simulator's loop"
    )
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="arm-soak-") as tmp:
        bag = Path(tmp) / "bag"
        result = soak(args.minutes, args.every, bag, args.composed)
        s = summary(result)
        bag_ok = (bag / "metadata.yaml").is_file()
        s["bag_valid"] = bag_ok
        if bag_ok:
            from arm_control.bagdata import read_bag

            s["bag_states"] = int(read_bag(bag).t.size)
    print(json.dumps(s, indent=2))
    growth = s.get("rss_growth_pct_after_first_sample", {})
    print(
        "goal: memory growth < 5 % after the first sample:",
        "met" if growth and max(growth.values()) < 5.0 else "NOT MET",
    )
    if args.json:
        Path(args.json).write_text(json.dumps({**result, "summary": s}, indent=2))
    return 0 if s["alive_to_the_end"] and bag_ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
