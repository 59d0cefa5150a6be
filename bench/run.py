"""Benchmarks of the arm workspace (`make bench`): prints a table, asserts nothing.

Each goal is printed with its figure and, where it is relative, the peer it is
compared with, measured in the same run (the machine is noisy: only ratios
taken within one run mean anything).  Sections: model, control, graph, load,
startup, foxglove, spatial, sweep (default: all).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
for pkg in ("arm_msgs_py", "arm_sim", "arm_control"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

from arm_sim.model import PlanarArm  # noqa: E402
from arm_sim.physics import ArmPhysics, Friction  # noqa: E402

ROWS: list[tuple[str, str, str, str, str]] = []


def per_call_us(fn: Callable[[], object], number: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` mean time of one call [us]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best * 1e6


def row(name: str, value: float, unit: str, goal: str = "", met: bool | None = None) -> None:
    """One line of the table; ``met`` says whether the goal is reached (None: no goal)."""
    verdict = "" if met is None else ("met" if met else "NOT MET")
    ROWS.append((name, f"{value:,.1f}", unit, goal, verdict))


def bench_model() -> None:
    """The compiled physics next to MuJoCo stepping the same arm, in the same run."""
    from peer_mujoco import step_rate

    arm = PlanarArm([1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [0.5, 0.5, 0.5], [1.0 / 12.0] * 3)
    q = np.array([0.3, -0.4, 0.8])
    qd = np.array([0.5, -0.2, 0.9])
    row("model: terms(q, qd), new arrays", per_call_us(lambda: arm.terms(q, qd), 20000), "us/call")
    out = arm.new_terms()
    row(
        "model: terms(q, qd, out), in place",
        per_call_us(lambda: arm.terms(q, qd, out), 20000),
        "us/call",
    )
    friction = Friction.create(
        3, viscous=[0.2, 0.1, 0.05], coulomb=[0.3, 0.2, 0.1], static=[0.6, 0.4, 0.2]
    )
    mj = step_rate()
    row("MuJoCo mj_step/s from a Python loop (RK4, 3 links)", mj, "steps/s")
    tau = np.zeros(3)
    for substeps in (1, 2):
        phys = ArmPhysics(arm, friction, dt=1e-3, substeps=substeps)
        phys.reset(q, qd)
        us = per_call_us(lambda phys=phys: phys.advance(tau), 20000)
        rate = substeps * 1e6 / us
        row(
            f"physics: RK4 steps/s, friction (advance, substeps={substeps})",
            rate,
            "steps/s",
            f">= MuJoCo: ratio {rate / mj:.2f}",
            rate >= mj,
        )
    phys = ArmPhysics(arm, friction, dt=1e-3, substeps=2)
    phys.reset(q, qd)
    row(
        "physics: step() with the returned state (substeps=2)",
        per_call_us(lambda: phys.step(tau), 20000),
        "us/call",
    )
    # the simulator's MuJoCo engine (engine: mujoco): the same period, friction and state
    from arm_sim.mujoco_engine import MujocoPhysics

    native = ArmPhysics(arm, friction, dt=1e-3, substeps=2)
    engine = MujocoPhysics(
        arm, friction, dt=1e-3, substeps=2, obstacles=np.array([[1.45, 1.25, 2.8, 1.25]])
    )
    for ph in (native, engine):
        ph.reset(q, qd)
    us_native = per_call_us(lambda: native.advance(tau), 20000)
    us_engine = per_call_us(lambda: engine.advance(tau), 20000)
    row(
        "engine native: control periods/s (2 RK4 steps each, friction)",
        1e6 / us_native,
        "periods/s",
    )
    row(
        "engine mujoco: control periods/s (2 RK4 mj_step, friction, a wall)",
        1e6 / us_engine,
        "periods/s",
        f"ratio to native {us_native / us_engine:.2f}",
    )
    # the seven-link showcase's arm, against MuJoCo stepping the same arm
    from peer_mujoco import step_rate_links

    from arm_sim.arm_params import arm_from_params
    from arm_sim.scenario import load_scenario

    p7 = load_scenario(ROOT / "config" / "scenarios" / "redundant_7link.yaml").params("simulator")
    arm7 = arm_from_params(p7)
    mj7 = step_rate_links(
        arm7.link_lengths, arm7.link_masses, arm7.com_fractions, arm7.link_inertias
    )
    row("MuJoCo mj_step/s from a Python loop (RK4, 7 links)", mj7, "steps/s")
    f7 = Friction.create(7, viscous=0.05, coulomb=0.05)
    phys7 = ArmPhysics(arm7, f7, dt=1e-3, substeps=1)
    phys7.reset(np.full(7, 0.1), np.full(7, 0.3))
    tau7 = np.zeros(7)
    rate7 = 1e6 / per_call_us(lambda: phys7.advance(tau7), 20000)
    row(
        "physics: RK4 steps/s, friction, 7 links (advance, substeps=1)",
        rate7,
        "steps/s",
        f">= MuJoCo (7 links): ratio {rate7 / mj7:.2f}",
        rate7 >= mj7,
    )


def bench_control() -> None:
    from peer_mujoco import osc_real_time_factor

    from arm_control.controller import Controller
    from arm_control.offline import run_scenario
    from arm_msgs_py.reference import Reference
    from arm_sim.scenario import load_scenario

    for name in (
        "q2_joint_space",
        "q3_operational_space",
        "q4_task_hierarchy",
        "q5_obstacle_avoidance",
    ):
        scen = load_scenario(ROOT / "config" / "scenarios" / f"{name}.yaml")
        data = run_scenario(scen, duration=0.5)
        ctrl = Controller.from_params(scen.params("controller"), strict=False)
        # a state and setpoint from the run, where every level of the stack is evaluated
        k = len(data.t) // 2
        q, qd = data.q[k], data.qd[k]
        coords = tuple(data.setpoint)
        rows = np.array([data.setpoint[c][k] for c in coords])  # (m, 3)
        setpoint = Reference(coords, rows[:, 0], rows[:, 1], rows[:, 2])
        us = per_call_us(
            lambda ctrl=ctrl, q=q, qd=qd, sp=setpoint: ctrl.update(0.0, q, qd, sp), 5000
        )
        levels = len(ctrl.stack.tasks)
        q5 = name.startswith("q5")
        row(
            f"controller tick: {name} ({levels} level{'s' * (levels > 1)})",
            us,
            "us/tick",
            "<= 20" if q5 else "",
            us <= 20.0 if q5 else None,
        )
    # the q5 tick while the barrier holds the arm (the active set searched every tick), and
    # with the wall replaced by a round obstacle of 100 segments (400 barrier rows)
    path = ROOT / "config" / "scenarios" / "q5_obstacle_avoidance.yaml"
    a = np.linspace(0.0, 2.0 * np.pi, 101)
    pts = np.column_stack([1.65 + 0.25 * np.cos(a), 1.2 + 0.25 * np.sin(a)])
    polygon = np.concatenate([pts[:-1], pts[1:]], axis=1).ravel().tolist()
    for label, segments, goal in (("wall", None, 30.0), ("100 segments", polygon, 200.0)):
        scen = load_scenario(path)
        if segments is not None:
            scen.common["obstacles.segments"] = segments
        data = run_scenario(scen)
        ctrl = Controller.from_params(scen.params("controller"), strict=False)
        engaged = np.flatnonzero(np.nansum(data.activation["obstacle"], axis=1) > 0)
        k = int(engaged[len(engaged) // 2])
        coords = tuple(data.setpoint)
        rows = np.array([data.setpoint[c][k] for c in coords])
        setpoint = Reference(coords, rows[:, 0], rows[:, 1], rows[:, 2])
        q, qd = data.q[k], data.qd[k]
        us = per_call_us(
            lambda ctrl=ctrl, q=q, qd=qd, sp=setpoint: ctrl.update(0.0, q, qd, sp), 2000
        )
        row(f"controller tick: q5, barrier engaged ({label})", us, "us/tick", f"<= {goal:g}",
            us <= goal)  # fmt: skip
    # the seven-link showcase: four levels, the barriers engaged (joint limits, obstacles)
    scen7 = load_scenario(ROOT / "config" / "scenarios" / "redundant_7link.yaml")
    data7 = run_scenario(scen7)
    ctrl7 = Controller.from_params(scen7.params("controller"), strict=False)
    act = np.nansum(data7.activation["obstacle"], axis=1)
    k = int(np.flatnonzero(act > 0)[len(np.flatnonzero(act > 0)) // 2])
    coords = tuple(data7.setpoint)
    rows = np.array([data7.setpoint[c][k] for c in coords])
    sp7 = Reference(coords, rows[:, 0], rows[:, 1], rows[:, 2])
    us7 = per_call_us(lambda: ctrl7.update(0.0, data7.q[k], data7.qd[k], sp7), 2000)
    row("controller tick: 7 links, 4 levels, barrier engaged", us7, "us/tick", "<= 40", us7 <= 40.0)
    # closed loop, 30 s of sim time; start-up (scenario check, first tick) excluded
    q5 = load_scenario(ROOT / "config" / "scenarios" / "q5_obstacle_avoidance.yaml")
    t0 = time.perf_counter()
    run_scenario(q5, duration=0.001)
    startup = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_scenario(q5, duration=30.0)
    rtf = 30.0 / max(time.perf_counter() - t0 - startup, 1e-9)
    peer = osc_real_time_factor(30.0)
    row("MuJoCo + numpy OSC peer, 30 s closed loop", peer, "x real time")
    row(
        "offline q5 closed loop, 30 s (start-up excluded)",
        rtf,
        "x real time",
        f">= peer: ratio {rtf / peer:.2f}",
        rtf >= peer,
    )
    for name in (
        "q2_joint_space",
        "q3_operational_space",
        "q4_task_hierarchy",
        "q5_obstacle_avoidance",
    ):
        path = ROOT / "config" / "scenarios" / f"{name}.yaml"
        t0 = time.perf_counter()
        data = run_scenario(path)
        wall = time.perf_counter() - t0
        row(f"offline run: {name} ({data.t[-1]:.0f} s sim, with start-up)", wall * 1e3, "ms wall")


def _ros_env(base: int) -> dict[str, str]:
    import os

    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(base + os.getpid() % 50)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def _ring(env, *extra: str) -> float:
    import json
    import subprocess

    res = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "ring.py"), "--ticks", "4000", *extra],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        check=True,
    )
    return json.loads(res.stdout.strip().splitlines()[-1])["ticks_per_s"]


def _bringup(env, *extra: str, record: bool = True) -> str:
    """The output of one q5 run through bringup (recorded to a scratch bag): separate
    processes unless ``extra`` names another placement (``--composed``, ``--in-process``)."""
    import shutil
    import subprocess
    import tempfile

    from arm_bringup.cli import with_placement

    bag = Path(tempfile.mkdtemp(prefix="arm-bench-")) / "bag"
    try:
        res = subprocess.run(
            [
                "ros2",
                "run",
                "arm_bringup",
                "bringup",
                str(ROOT / "config/scenarios/q5_obstacle_avoidance.yaml"),
                *with_placement([*(["--record", str(bag)] if record else []), *extra]),
            ],
            capture_output=True,
            text=True,
            timeout=600,
            env=env,
        )
    finally:
        shutil.rmtree(bag.parent, ignore_errors=True)
    return res.stdout + res.stderr


def _graph(env, *extra: str, record: bool = True) -> float:
    import re

    out = _bringup(env, "--quiet", *extra, record=record)
    return float(re.search(r"rate\s+(\d+) ticks/s", out).group(1))


def bench_graph() -> None:
    """Lockstep ticks/s of the q5 graph next to the transport floors, measured alternately
    in the same run (best of two each: the machine is noisy)."""
    env = _ros_env(100)
    _graph(env, "--in-process")  # warm the page cache
    floor = max(_ring(env, "--shaped") for _ in range(2))
    g = max(_graph(env) for _ in range(2))
    g_plain = max(_graph(env, record=False) for _ in range(2))
    floor_in = max(_ring(env, "--shaped", "--in-process") for _ in range(2))
    g_in = max(_graph(env, "--in-process", record=False) for _ in range(2))
    g_in_rec = max(_graph(env, "--in-process") for _ in range(2))
    g_co = max(_graph(env, "--composed", record=False) for _ in range(2))
    g_co_rec = max(_graph(env, "--composed") for _ in range(2))
    mujoco = ROOT / "bench" / "engine_mujoco.yaml"
    # the engines alternately, three times each (the machine drifts between runs)
    pairs = [(_graph(env), _graph(env, "--params", str(mujoco))) for _ in range(3)]
    g_nat, g_mj = max(p[0] for p in pairs), max(p[1] for p in pairs)
    plain = [
        (_graph(env, record=False), _graph(env, "--params", str(mujoco), record=False))
        for _ in range(3)
    ]
    p_nat, p_mj = max(p[0] for p in plain), max(p[1] for p in plain)
    bare = _ring(env, "--hops", "2")
    row("bare ring: 2 hops, separate processes", bare, "ticks/s")
    row("shaped floor: the graph's topics and fan-out, separate processes", floor, "ticks/s")
    row(
        "graph q5 lockstep, recorded, separate processes",
        g,
        "ticks/s",
        f">= 0.85 x shaped floor: ratio {g / floor:.2f}",
        g >= 0.85 * floor,
    )
    row("graph q5 lockstep, not recorded, separate processes", g_plain, "ticks/s")
    row("graph q5 lockstep, recorded, engine native (alternating with mujoco)", g_nat, "ticks/s")
    row(
        "graph q5 lockstep, recorded, engine mujoco",
        g_mj,
        "ticks/s",
        f">= 0.9 x engine native: ratio {g_mj / g_nat:.2f}",
        g_mj >= 0.9 * g_nat,
    )
    row("graph q5 lockstep, not recorded, engine native (alternating)", p_nat, "ticks/s")
    row(
        "graph q5 lockstep, not recorded, engine mujoco",
        p_mj,
        "ticks/s",
        f">= 0.9 x engine native: ratio {p_mj / p_nat:.2f}",
        p_mj >= 0.9 * p_nat,
    )
    row("shaped floor, one process", floor_in, "ticks/s")
    row("graph q5 lockstep, --in-process", g_in, "ticks/s", ">= 5,000", g_in >= 5000)
    row("graph q5 lockstep, recorded, --in-process", g_in_rec, "ticks/s")
    row(
        "graph q5 lockstep, --composed (controller in the simulator's loop)",
        g_co,
        "ticks/s",
        f"ratio to separate processes {g_co / g_plain:.2f}",
    )
    row(
        "graph q5 lockstep, recorded, --composed",
        g_co_rec,
        "ticks/s",
        f"ratio to separate processes {g_co_rec / g:.2f}",
    )


def bench_recording() -> None:
    """The recorder's cost and the bag's size, q5 through the graph, chunk compression off
    and on (zstd, the default), alternately in the same run (best of two each)."""
    import re

    env = _ros_env(120)
    figures: dict[str, list[tuple[float, float]]] = {"none": [], "zstd": []}
    for _ in range(2):
        for mode in ("none", "zstd"):
            extra = ROOT / "bench" / f".recorder_{mode}.yaml"
            extra.write_text(f"recorder:\n  ros__parameters:\n    compression: {mode}\n")
            try:
                out = _bringup(env, "--params", str(extra))
            finally:
                extra.unlink()
            m = re.search(r"wrote \d+ messages to \S+: ([\d.]+) MiB, ([\d.]+) s of CPU", out)
            if m:
                figures[mode].append((float(m.group(2)), float(m.group(1))))
    if not figures["none"] or not figures["zstd"]:
        row("recording: no recorder summary", float("nan"), "")
        return
    cpu_none, size_none = min(figures["none"])
    cpu_zstd, size_zstd = min(figures["zstd"])
    row("recording q5 (6 s, every topic), no compression: recorder CPU", cpu_none, "s")
    row("recording q5, no compression: bag", size_none, "MiB")
    row(
        "recording q5, zstd chunks (default): recorder CPU",
        cpu_zstd,
        "s",
        f"<= 1.10 x uncompressed: ratio {cpu_zstd / cpu_none:.2f}",
        cpu_zstd <= 1.10 * cpu_none,
    )
    row("recording q5, zstd chunks: bag", size_zstd, "MiB", "<= 4 MB", size_zstd * 2**20 <= 4e6)


# the goals of real time at 1 kHz, recorded: (late ticks %, state->command p99 us, answered %)
# against the machine's floor (bench/floor.py, measured in the same run, the same load):
# (late ticks: at most max(this %, twice the floor's); state->command p99: at most the
# floor's p99 + this [us]; answered: at least this %); None: no goal
REALTIME_GOALS = {
    ("composed", False): (0.1, 200.0, 99.9),
    ("composed", True): (0.5, 500.0, 99.5),
    ("processes", False): (0.1, 1000.0, 99.0),  # the stretch goal of separate processes
    ("processes", True): (1.0, None, None),
}
REALTIME_RUNS = 3  # runs of each case, alternating; the median is reported (noisy machine)
FLOOR_S = 5.0  # [s] a floor measurement


def _floor(loaded: bool) -> tuple[float, float] | None:
    """(late %, p99 lateness us) of the bare 1 kHz SCHED_FIFO loop (bench/floor.py)."""
    import json
    import subprocess

    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if loaded else None
    try:
        out = subprocess.run(
            [sys.executable, str(ROOT / "bench" / "floor.py"), str(FLOOR_S)],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    try:
        got = json.loads(out.stdout)
    except json.JSONDecodeError:
        print(out.stdout[-1000:] + out.stderr[-1000:], file=sys.stderr)
        return None
    return got["late_pct"], got["p99_us"]


def _realtime_figures(env, composed: bool, loaded: bool) -> tuple[float, ...] | None:
    """(ticks, late %, p50 us, p99 us, answered %) of one recorded real-time q5 run."""
    import re
    import subprocess

    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if loaded else None
    try:
        out = _realtime(env, *(["--composed"] if composed else []))
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    m = re.search(
        r"stopping after (\d+) ticks: (\d+) ticks/s, late ticks (\d+), state-to-command "
        r"latency p50 (\S+) us, p99 (\S+) us, answered (\S+) %",
        out,
    )
    if not m:
        print(out[-2000:], file=sys.stderr)
        return None
    ticks, _, late, p50, p99, answered = m.groups()
    return (
        float(ticks),
        100.0 * int(late) / max(int(ticks), 1),
        float(p50),
        float(p99),
        float(answered),
    )


def bench_load() -> None:
    """Real-time mode at 1 kHz, recorded, composed (the controller in the simulator's
    loop) and as separate processes, alone and with the other core fully loaded by a busy
    process: the simulator's own late ticks, state-to-command latency and the share of
    states answered by their own command while still current, against the machine's
    floor (a bare 1 kHz SCHED_FIFO loop, bench/floor.py) under the same load.  Each case
    runs REALTIME_RUNS times, the cases and the floors alternating; the median of each
    figure is reported."""
    env = _ros_env(150)
    cases = [(mode, loaded) for loaded in (False, True) for mode in ("composed", "processes")]
    runs: dict[tuple[str, bool], list[tuple[float, ...]]] = {c: [] for c in cases}
    floors: dict[bool, list[tuple[float, float]]] = {False: [], True: []}
    for _ in range(REALTIME_RUNS):
        for loaded in (False, True):
            got = _floor(loaded)
            if got is not None:
                floors[loaded].append(got)
        for mode, loaded in cases:
            got = _realtime_figures(env, mode == "composed", loaded)
            if got is not None:
                runs[(mode, loaded)].append(got)
    floor = {}
    for loaded in (False, True):
        tag = f"real-time floor (bare 1 kHz SCHED_FIFO loop), {'other core busy' if loaded else 'idle'}"
        got = floors[loaded]
        floor[loaded] = tuple(np.median(np.array(got), axis=0)) if got else (0.0, 0.0)
        row(f"{tag}: late wake-ups (median of {len(got)})", floor[loaded][0], "%")
        row(f"{tag}: p99 lateness", floor[loaded][1], "us")
    for mode, loaded in cases:
        tag = f"real-time 1 kHz, recorded, {mode}, {'other core busy' if loaded else 'idle'}"
        got = runs[(mode, loaded)]
        if not got:
            row(f"{tag}: no summary", float("nan"), "")
            continue
        ticks, late, p50, p99, answered = np.median(np.array(got), axis=0)
        late_min, p99_over, answered_goal = REALTIME_GOALS[(mode, loaded)]
        floor_late, floor_p99 = floor[loaded]
        late_goal = max(late_min, 2.0 * floor_late)
        row(f"{tag}: ticks (median of {len(got)} runs)", ticks, "ticks")
        row(f"{tag}: late ticks", late, "%", f"<= {late_goal:.2g} %", late <= late_goal)
        row(f"{tag}: state->command p50", p50, "us")
        if p99_over is None:
            row(f"{tag}: state->command p99", p99, "us")
        else:
            p99_goal = floor_p99 + p99_over
            row(f"{tag}: state->command p99", p99, "us", f"<= {p99_goal:,.0f} (floor + {p99_over:g})",
                p99 <= p99_goal)  # fmt: skip
        if answered_goal is None:
            row(f"{tag}: states answered while still current", answered, "%")
        else:
            row(
                f"{tag}: states answered while still current",
                answered,
                "%",
                f">= {answered_goal:g} %",
                answered >= answered_goal,
            )


def _client(port: int, stop, subscribed, reads: bool) -> None:
    """A Foxglove client that subscribes to every channel; then it keeps reading
    (``reads``) or never reads again (a slow client: its socket fills, and the server
    must drop for it rather than hold the graph)."""
    import json as _json

    from websockets.sync.client import connect

    deadline = time.monotonic() + 60.0
    ws = None
    while ws is None and time.monotonic() < deadline and not stop.is_set():
        try:
            ws = connect(
                f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_queue=4,
                legacy=True,
            )  # fmt: skip
        except OSError:
            time.sleep(0.05)
    if ws is None:
        return
    channels: dict[str, int] = {}
    end = time.monotonic() + 3.0
    while time.monotonic() < end and len(channels) < 8:
        try:
            frame = ws.recv(timeout=0.2)
        except TimeoutError:
            continue
        if isinstance(frame, str):
            msg = _json.loads(frame)
            if msg.get("op") == "advertise":
                channels.update({c["topic"]: c["id"] for c in msg["channels"]})
    subs = [{"id": i + 1, "channelId": cid} for i, cid in enumerate(channels.values())]
    ws.send(_json.dumps({"op": "subscribe", "subscriptions": subs}))
    subscribed.set()
    while reads and not stop.is_set():
        try:
            ws.recv(timeout=0.2)
        except TimeoutError:
            continue
        except Exception:
            break
    stop.wait(600.0)
    ws.close()


def bench_foxglove() -> None:
    """Lockstep q5 (20 s of sim time) with the Foxglove bridge: no bridge, the bridge with
    no client, with a client that subscribes to every topic and reads, and with one that
    subscribes to every topic and stops reading; then real time at 1 kHz with the slow
    client.  Best of two each, alternating."""
    import re
    import socket
    import threading

    env = _ros_env(180)  # domains 180-229 (Fast DDS takes up to 232)

    def port() -> int:
        with socket.socket() as sk:
            sk.bind(("127.0.0.1", 0))
            return sk.getsockname()[1]

    def with_client(reads: bool, *extra: str) -> str:
        p = port()
        stop, subscribed = threading.Event(), threading.Event()
        th = threading.Thread(target=_client, args=(p, stop, subscribed, reads), daemon=True)
        th.start()
        try:
            out = _bringup(env, "--quiet", *extra, "--foxglove", str(p), record=False)
        finally:
            stop.set()
            th.join(10.0)
        return out if subscribed.is_set() else ""

    def rate(out: str) -> float:
        m = re.search(r"rate\s+(\d+) ticks/s", out)
        return float(m.group(1)) if m else float("nan")

    runs: dict[str, list[float]] = {"plain": [], "idle": [], "reading": [], "slow": []}
    for _ in range(2):
        runs["plain"].append(_graph(env, "--duration", "20", record=False))
        runs["idle"].append(
            _graph(env, "--duration", "20", "--foxglove", str(port()), record=False)
        )
        runs["reading"].append(rate(with_client(True, "--duration", "20")))
        runs["slow"].append(rate(with_client(False, "--duration", "20")))
    base, idle, reading, slow = (max(runs[k]) for k in ("plain", "idle", "reading", "slow"))
    row("lockstep q5 20 s: no bridge", base, "ticks/s")
    row("lockstep q5 20 s: bridge, no client", idle, "ticks/s")
    row("lockstep q5 20 s: a client reading every topic (100 Hz)", reading, "ticks/s")
    row(
        "lockstep q5 20 s: a client that stops reading",
        slow,
        "ticks/s",
        f">= 0.95 x a reading client: {slow / reading:.3f}",
        slow >= 0.95 * reading,
    )
    row(
        "lockstep q5 20 s: a client that stops reading, vs none",
        slow,
        "ticks/s",
        f">= 0.95 x no client: {slow / idle:.3f}",
        slow >= 0.95 * idle,
    )
    out = with_client(False, "--realtime", "--duration", "10")
    m = re.search(r"stopping after (\d+) ticks: \d+ ticks/s, late ticks (\d+)", out)
    if m:
        ticks, late = (int(v) for v in m.groups())
        pct = 100.0 * late / max(ticks, 1)
        row("real time 1 kHz 10 s, a client that stops reading: late ticks", pct, "%",
            "<= 0.5 %", pct <= 0.5)  # fmt: skip


def _realtime(env, *extra: str, seconds: float = 6.0) -> str:
    """The simulator's closing summary of a recorded real-time run through bringup."""
    return _bringup(env, "--realtime", "--duration", str(seconds), *extra)


def bench_startup() -> None:
    """Launch to ready for each node, with the compile cache warm (run once before)."""
    import subprocess

    env = _ros_env(180)  # domains 180-229 (Fast DDS takes up to 232)
    scen = str(ROOT / "config/scenarios/q5_obstacle_avoidance.yaml")
    ready = {
        ("arm_sim", "simulator"): "waiting for",
        ("arm_control", "controller"): "task stack:",
        ("arm_control", "trajectory"): "trajectory of",
    }
    for (package, exe), marker in ready.items():
        best = float("inf")
        for _ in range(2):
            t0 = time.monotonic()
            proc = subprocess.Popen(
                ["ros2", "run", package, exe, "--ros-args", "--params-file", scen],
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                env=env,
            )
            took = float("nan")
            try:
                for line in proc.stdout:
                    if marker in line:
                        took = time.monotonic() - t0
                        break
            finally:
                proc.send_signal(2)
                proc.wait(timeout=30)
            best = min(best, took)
        row(f"start-up: {exe} ready after launch (warm cache)", best, "s", "<= 2", best <= 2.0)


SECTIONS: dict[str, Callable[[], None]] = {
    "model": bench_model,
    "control": bench_control,
    "graph": bench_graph,
    "recording": bench_recording,
    "load": bench_load,
    "startup": bench_startup,
    "foxglove": bench_foxglove,
    "spatial": lambda: __import__("spatial").bench_spatial(row, per_call_us),
    "sweep": lambda: __import__("sweep").bench_sweep(row),
}


def machine() -> str:
    """The machine the figures are from."""
    import os
    import platform

    cpu = platform.processor() or "cpu"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"machine: {cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "sections", nargs="*", help=f"sections: {', '.join(SECTIONS)} (default: all)"
    )
    args = parser.parse_args()
    unknown = [s for s in args.sections if s not in SECTIONS]
    if unknown:
        parser.error(f"unknown section(s) {unknown}; known: {list(SECTIONS)}")
    for name in args.sections or SECTIONS:
        SECTIONS[name]()
    header = ("benchmark", "value", "unit", "goal", "")
    widths = [max(len(r[i]) for r in [header, *ROWS]) for i in range(5)]
    print(machine())
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    print("  ".join("-" * w for w in widths))
    for r in ROWS:
        cells = [r[0].ljust(widths[0]), r[1].rjust(widths[1]), r[2].ljust(widths[2])]
        print("  ".join([*cells, r[3].ljust(widths[3]), r[4]]).rstrip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
