#!/usr/bin/env python3
"""The soak: the q5 graph in real time at 1 kHz, recorded, with the Foxglove bridge and a
client subscribed to every topic, for a long time (``make soak``: 30 min).

    python tools/soak.py --minutes 30 [--every 60] [--json out.json] [--composed]
        [--params EXTRA.yaml ...]

Every ``--every`` seconds it prints one row: the resident memory [MiB] and open file
descriptors of every node process, and the simulator's late ticks and answered share
over that interval (from its /diagnostics, read by a node of the soak's own), the
messages a second the client got through the bridge, each process's busiest threads, and
the machine's floor measured beside the graph (bench/floor.py).
At the end: the memory growth of each node after the first row, the last five rows
against the first five, and the rows late beyond max(0.5 %, twice the floor beside them).  Exit status 0
when it ran to the end with every node alive and the bag valid; the goals (growth
under 5 %, no drift) are printed, not asserted, as make bench does.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

sys.path.insert(0, str(ROOT / "tools"))

from soak_probes import (  # noqa: E402
    NODES,
    Figures,
    children,
    cpu_s,
    fds,
    floor_probe,
    floor_result,
    rss_mib,
    steal_s,
    thread_cpu_s,
)


def soak(
    minutes: float,
    every: float,
    bag: Path,
    composed: bool = False,
    log_path: Path | None = None,
    params: tuple[str, ...] = (),
    stalls: tuple[tuple[str, float, float], ...] = (),
) -> dict:
    from foxglove_client import FoxgloveClient
    from rosgraph import domain_id, free_port

    port = free_port()
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(domain_id()))  # one no participant here uses
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    log = open(log_path or bag.parent / "soak.log", "w")  # bringup's and every node's output
    seconds = minutes * 60.0
    proc = subprocess.Popen(
        [
            "ros2", "run", "arm_bringup", "bringup",
            str(ROOT / "config/scenarios/q5_obstacle_avoidance.yaml"),
            "--realtime", "--duration", str(seconds + 30.0), "--foxglove", str(port),
            "--record", str(bag), "--timeout", str(seconds + 300.0),
            "--composed" if composed else "--separate",
            *(arg for f in params for arg in ("--params", f)),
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
        for topic in list(client.channels):  # everything
            client.subscribe(topic)
        stop = threading.Event()
        received = [0]  # messages the client got

        paused = threading.Event()  # --stall client: the client stops reading

        def pump() -> None:  # a client that reads everything, as Foxglove does
            while not stop.is_set():
                if paused.is_set():
                    time.sleep(0.05)
                    continue
                client.pump(0.2)
                received[0] += len(client.messages)
                client.messages.clear()

        figures = Figures(int(env["ROS_DOMAIN_ID"]))
        status = figures.status
        reader = threading.Thread(target=pump, daemon=True)
        reader.start()
        t0 = time.monotonic()
        for name, at, length in stalls:  # faults injected: a reader that stops a while
            threading.Thread(
                target=_stall, args=(proc.pid, name, t0 + at, length, paused), daemon=True
            ).start()
        last = {"ticks": 0, "late": 0, "published": 0, "answered": 0, "cpu": {}, "t": t0}
        last["threads"], last["received"] = {}, 0
        last["steal"] = steal_s()
        header = f"{'min':>5} " + " ".join(f"{n[:10]:>10}" for n in NODES)
        print(
            f"{header}   (RSS MiB)  late ticks  answered  p99 us  CPU % (same order)  fds  steal  floor late/p99  client",
            flush=True,
        )
        probe = floor_probe(every - 1.0)
        while time.monotonic() - t0 < seconds:
            time.sleep(max(0.0, t0 + every * (len(rows) + 1) - time.monotonic()))
            if proc.poll() is not None:
                break
            pids = children(proc.pid)
            if composed:  # the simulator and the controller live in bringup itself
                pids["simulator"] = pids["controller"] = proc.pid
            now = time.monotonic()
            cpu = {n: cpu_s(p) for n, p in pids.items()}
            by_pid = {p: n for n, p in sorted(pids.items())}  # one name a process
            threads = {n: thread_cpu_s(p) for p, n in by_pid.items()}
            steal = steal_s()
            floor = floor_result(probe)
            probe = floor_probe(every - 1.0)
            ticks, late = int(status.get("ticks", 0)), int(status.get("late_ticks", 0))
            published = int(status.get("states_published", 0))
            answered = int(status.get("states_answered", 0))
            span = now - last["t"]
            row = {
                "minute": round((now - t0) / 60.0, 2),
                "rss_mib": {n: round(rss_mib(p), 1) for n, p in pids.items()},
                "fds": {n: fds(p) for n, p in pids.items()},
                "cpu_pct": {
                    n: round(100.0 * (c - last["cpu"].get(n, 0.0)) / span, 1)
                    for n, c in cpu.items()
                },
                # each process's threads that used at least 1 % of a core [%]
                "thread_cpu_pct": {
                    n: _thread_pct(ts, last["threads"].get(n, {}), span)
                    for n, ts in threads.items()
                },
                # what the client reading everything got through the bridge [1/s]
                "client_msgs_per_s": round((received[0] - last["received"]) / span, 1),
                "ticks": ticks - last["ticks"],
                "late_ticks": late - last["late"],
                "published": published - last["published"],
                "answered": answered - last["answered"],
                # the simulator's window: its newest 100,000 states (100 s at 1 kHz)
                "latency_p99_us": float(status.get("latency_p99_us", "nan")),
                # the share of the machine's CPUs the hypervisor took (a VM's steal time):
                # a late minute with steal is the host's, not the loop's
                "floor_late_pct": round(floor["late_pct"], 3),
                "floor_p99_us": round(floor["p99_us"], 1),
                "floor_worst_us": round(floor["worst_us"], 1),
                "steal_pct": round(
                    100.0 * (steal - last["steal"]) / span / (os.cpu_count() or 1), 2
                ),
            }
            last = {
                "ticks": ticks, "late": late, "published": published, "answered": answered,
                "cpu": cpu, "t": now, "steal": steal, "threads": threads, "received": received[0],
            }  # fmt: skip
            rows.append(row)
            rss = " ".join(f"{row['rss_mib'].get(n, float('nan')):>10.1f}" for n in NODES)
            open_fds = "/".join(str(row["fds"].get(n, "-")) for n in NODES)
            load = "/".join(f"{row['cpu_pct'].get(n, 0.0):.0f}" for n in NODES)
            print(
                f"{row['minute']:>5.1f} {rss}   {_pct(row, 'late_ticks', 'ticks'):9.3f} %  "
                f"{_pct(row, 'answered', 'published'):7.2f} %  {row['latency_p99_us']:6.0f}  "
                f"{load:>18}  {open_fds}  {row['steal_pct']:.1f} %  "
                f"{row['floor_late_pct']:.3f} %/{row['floor_p99_us']:.0f} us  "
                f"client {row['client_msgs_per_s']:.0f}/s",
                flush=True,
            )
            print(f"{'':>5} threads [% of a core]: {_busiest(row['thread_cpu_pct'])}", flush=True)
        probe.kill()
        probe.wait()
        stop.set()
        reader.join(timeout=5)
        client.close()
        figures.close()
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


def _stall(bringup: int, name: str, at: float, length: float, paused) -> None:
    """Stop node ``name`` (SIGSTOP, or the client's reading) for ``length`` s at ``at``."""
    time.sleep(max(0.0, at - time.monotonic()))
    pid = None if name == "client" else children(bringup).get(name, bringup)
    print(f"stall: {name} stopped for {length:g} s", flush=True)
    if pid is None:
        paused.set()
    else:
        os.kill(pid, signal.SIGSTOP)
    time.sleep(length)
    if pid is None:
        paused.clear()
    else:
        os.kill(pid, signal.SIGCONT)


def _thread_pct(now: dict, before: dict, span: float) -> dict[str, float]:
    """The threads that used at least 1 % of a core over ``span`` [%], busiest first."""
    pct = {t: round(100.0 * (c - before.get(t, 0.0)) / span, 1) for t, c in now.items()}
    return {t: p for t, p in sorted(pct.items(), key=lambda kv: -kv[1]) if p >= 1.0}


def _busiest(threads: dict[str, dict[str, float]], k: int = 4) -> str:
    """The ``k`` busiest threads of each process, for the printed row."""
    return " | ".join(
        f"{n}: " + ", ".join(f"{t} {pct:.0f}" for t, pct in list(ts.items())[:k])
        for n, ts in threads.items()
    )


def _pct(row: dict, part: str, whole: str) -> float:
    return 100.0 * row[part] / row[whole] if row[whole] else float("nan")


def _mean(rows: list[dict], key: str) -> float:
    return round(sum(r[key] for r in rows) / len(rows), 4) if rows else float("nan")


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
        k = min(5, max(1, len(rows) // 3))  # the first and the last five minutes
        first, final = rows[:k], rows[-k:]
        for r in rows:
            r["late_pct"] = _pct(r, "late_ticks", "ticks")
            r["answered_pct"] = _pct(r, "answered", "published")
        out["first_last_rows"] = k
        out["late_pct_first_last"] = (_mean(first, "late_pct"), _mean(final, "late_pct"))
        out["answered_pct_first_last"] = (
            _mean(first, "answered_pct"),
            _mean(final, "answered_pct"),
        )
        out["p99_us_first_last"] = (
            _mean(first, "latency_p99_us"),
            _mean(final, "latency_p99_us"),
        )
        out["floor_late_pct_first_last"] = (
            _mean(first, "floor_late_pct"),
            _mean(final, "floor_late_pct"),
        )
        out["late_pct_worst_row"] = round(max(r["late_pct"] for r in rows), 4)
        out["answered_pct_worst_row"] = round(min(r["answered_pct"] for r in rows), 4)
        # the rows whose late ticks exceed max(0.5 %, twice the floor measured beside them)
        out["rows_late_beyond_floor"] = [
            r["minute"] for r in rows if r["late_pct"] > max(0.5, 2.0 * r["floor_late_pct"])
        ]
    return out


def bag_gaps(t_s, largest: int = 5) -> dict:
    """The bag's states, how many of the tick grid between its first and last are missing,
    and where the largest gaps are ([sim time s, states missing])."""
    import numpy as np

    ns = np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)
    out = {"bag_states": int(ns.size), "bag_states_missing": 0, "bag_largest_gaps": []}
    steps = np.diff(ns)
    if not (steps > 0).any():
        return out
    step = int(steps[steps > 0].min())
    lost = np.maximum(np.round(steps / step).astype(np.int64) - 1, 0)
    out["bag_states_missing"] = int(lost.sum())
    worst = np.argsort(lost)[::-1][:largest]
    out["bag_largest_gaps"] = [
        [round(float(t_s[i]), 3), int(lost[i])] for i in worst if lost[i] > 0
    ]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--every", type=float, default=60.0, help="seconds between rows")
    parser.add_argument(
        "--json", default=None, help="write the rows and the summary here (the log beside: .log)"
    )
    parser.add_argument(
        "--composed", action="store_true", help="the controller in the simulator's loop"
    )
    parser.add_argument(
        "--params",
        action="append",
        default=[],
        metavar="EXTRA.yaml",
        help="parameters over the scenario's, as bringup --params (repeatable)",
    )
    parser.add_argument(
        "--stall",
        action="append",
        default=[],
        metavar="NODE@AT:SECONDS",
        help="stop a node (SIGSTOP) or the client for SECONDS at AT s from the start (repeatable)",
    )
    args = parser.parse_args(argv)
    stalls = []
    for spec in args.stall:
        name, _, rest = spec.partition("@")
        at, _, length = rest.partition(":")
        if name not in (*NODES, "client") or not at or not length:
            parser.error(f"--stall {spec!r}: NODE@AT:SECONDS, NODE one of {NODES} or client")
        stalls.append((name, float(at), float(length)))
    with tempfile.TemporaryDirectory(prefix="arm-soak-") as tmp:
        bag = Path(tmp) / "bag"
        log = Path(args.json).with_suffix(".log") if args.json else None  # kept beside it
        result = soak(
            args.minutes, args.every, bag, args.composed, log, tuple(args.params), tuple(stalls)
        )
        s = summary(result)
        bag_ok = (bag / "metadata.yaml").is_file()
        s["bag_valid"] = bag_ok
        if bag_ok:
            from arm_control.bagdata import read_bag

            s.update(bag_gaps(read_bag(bag).t))
    print(json.dumps(s, indent=2))
    growth = s.get("rss_growth_pct_after_first_sample", {})
    print(
        "goal: memory growth < 5 % after the first sample:",
        "met" if growth and max(growth.values()) < 5.0 else "NOT MET",
    )
    if "late_pct_first_last" in s:
        (l0, l1), (a0, a1) = s["late_pct_first_last"], s["answered_pct_first_last"]
        k = s["first_last_rows"]
        print(
            f"last {k} rows against the first {k}: late {l0:.3f} -> {l1:.3f} %, "
            f"answered {a0:.2f} -> {a1:.2f} %, p99 {s['p99_us_first_last'][0]:.0f} -> "
            f"{s['p99_us_first_last'][1]:.0f} us; the floor beside them: late "
            f"{s['floor_late_pct_first_last'][0]:.3f} -> {s['floor_late_pct_first_last'][1]:.3f} %"
        )
    if args.composed and "late_pct_worst_row" in s:
        ok = s["late_pct_worst_row"] <= 0.5 and s["answered_pct_worst_row"] >= 99.0
        print(
            "goal (composed): <= 0.5 % late and >= 99 % answered in every row:",
            "met" if ok else "NOT MET",
            f"(worst: {s['late_pct_worst_row']:.3f} % late, "
            f"{s['answered_pct_worst_row']:.2f} % answered)",
        )
        beyond = s["rows_late_beyond_floor"]
        print(
            "rows late beyond max(0.5 %, twice the floor measured beside them):",
            ", ".join(f"{m:g}" for m in beyond) if beyond else "none",
        )
    if args.json:
        Path(args.json).write_text(json.dumps({**result, "summary": s}, indent=2))
    return 0 if s["alive_to_the_end"] and bag_ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
