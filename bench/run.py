"""Benchmarks of the arm workspace (`make bench`): prints a table, asserts nothing.

Goals (from the issues): >= 20,000 RK4 steps/s for the three-link arm;
< 50 us per controller tick for the three-level Q5 stack.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("arm_msgs_py", "arm_sim", "arm_control"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

from arm_sim.model import PlanarArm  # noqa: E402
from arm_sim.physics import ArmPhysics, Friction  # noqa: E402

ROWS: list[tuple[str, str, str, str]] = []


def per_call_us(fn: Callable[[], object], number: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` mean time of one call [us]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best * 1e6


def row(name: str, value: float, unit: str, goal: str = "") -> None:
    ROWS.append((name, f"{value:,.1f}", unit, goal))


def bench_model() -> None:
    arm = PlanarArm([1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [0.5, 0.5, 0.5], [1.0 / 12.0] * 3)
    q = np.array([0.3, -0.4, 0.8])
    qd = np.array([0.5, -0.2, 0.9])
    row("model: A(q), 3 links", per_call_us(lambda: arm.mass_matrix(q), 20000), "us/call")
    row("model: b(q, qd), 3 links", per_call_us(lambda: arm.bias_forces(q, qd), 20000), "us/call")
    row(
        "model: terms(q, qd) (all at once)", per_call_us(lambda: arm.terms(q, qd), 20000), "us/call"
    )
    ql, qdl, tau = q.tolist(), qd.tolist(), [0.0, 0.0, 0.0]
    row(
        "model: forward dynamics, 3 links",
        per_call_us(lambda: arm.forward_dynamics_lists(ql, qdl, tau), 20000),
        "us/call",
    )
    friction = Friction.create(3, viscous=0.05, coulomb=0.1, static=0.2, stiction_velocity=0.02)
    for substeps in (1, 2):
        phys = ArmPhysics(arm, friction, dt=1e-3, substeps=substeps)
        phys.reset(q, qd)
        us = per_call_us(lambda phys=phys: phys.step([0.0, 0.0, 0.0]), 3000)
        row(
            f"physics: RK4 steps/s (substeps={substeps}, friction)",
            substeps * 1e6 / us,
            "steps/s",
            ">= 20,000",
        )


def bench_control() -> None:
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
        ctrl = Controller.from_params(scen.params("controller"))
        # a state and setpoint from the run, where every level of the stack is evaluated
        k = len(data.t) // 2
        q, qd = data.q[k], data.qd[k]
        coords = tuple(data.setpoint)
        rows = np.array([data.setpoint[c][k] for c in coords])  # (m, 3)
        setpoint = Reference(coords, rows[:, 0], rows[:, 1], rows[:, 2])
        us = per_call_us(
            lambda ctrl=ctrl, q=q, qd=qd, sp=setpoint: ctrl.update(0.0, q, qd, sp), 2000
        )
        levels = len(ctrl.stack.tasks)
        goal = "< 50" if name.startswith("q5") else ""
        row(f"controller tick: {name} ({levels} level{'s' * (levels > 1)})", us, "us/tick", goal)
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
        row(f"offline run: {name} ({data.t[-1]:.0f} s sim)", wall * 1e3, "ms wall", "")


def bench_graph() -> None:
    """Lockstep ticks/s of the whole graph next to the bare rclpy ring (same hops, types)."""
    import json
    import os
    import re
    import subprocess

    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

    def ring(*extra: str) -> float:
        res = subprocess.run(
            [
                sys.executable,
                str(ROOT / "bench" / "ring.py"),
                "--hops",
                "2",
                "--ticks",
                "4000",
                *extra,
            ],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
            check=True,
        )
        return json.loads(res.stdout.strip().splitlines()[-1])["ticks_per_s"]

    def graph(*extra: str) -> float:
        res = subprocess.run(
            [
                "ros2",
                "run",
                "arm_sim",
                "bringup",
                str(ROOT / "config/scenarios/q5_obstacle_avoidance.yaml"),
                "--quiet",
                *extra,
            ],
            capture_output=True,
            text=True,
            timeout=600,
            env=env,
            check=True,
        )
        return float(re.search(r"rate\s+(\d+) ticks/s", res.stdout).group(1))

    floor = ring()
    floor_in = ring("--in-process")
    g = graph()
    g_in = graph("--in-process")
    row("ring floor: 2 hops, separate processes", floor, "ticks/s")
    row("graph q5 lockstep, separate processes", g, "ticks/s", f"ratio {g / floor:.2f} (goal 0.8)")
    row("ring floor: 2 hops, one process", floor_in, "ticks/s")
    row("graph q5 lockstep, --in-process", g_in, "ticks/s", f"ratio {g_in / floor_in:.2f}")


def bench_load() -> None:
    """Real-time mode at 1 kHz, alone and with the other core fully loaded by a busy process:
    late ticks and the state-to-command latency the simulator sees."""
    import os
    import re
    import signal
    import subprocess

    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(150 + os.getpid() % 50)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    scen = str(ROOT / "config/scenarios/q5_obstacle_avoidance.yaml")

    def start(package: str, exe: str, *extra: str, out=subprocess.DEVNULL) -> subprocess.Popen:
        cmd = ["ros2", "run", package, exe, "--ros-args", "--params-file", scen, *extra]
        return subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, text=True)

    def run(loaded: bool, seconds: float = 6.0) -> None:
        hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if loaded else None
        ctrl = start("arm_control", "controller")
        traj = start("arm_control", "trajectory")
        sim = start(
            "arm_sim",
            "simulator",
            "-p",
            "mode:=realtime",
            "-p",
            "wait_for_subscribers:=2",
            out=subprocess.PIPE,
        )
        try:
            time.sleep(seconds)
        finally:
            for p in (sim, ctrl, traj):
                p.send_signal(signal.SIGINT)
            out, _ = sim.communicate(timeout=30)
            for p in (ctrl, traj):
                p.wait(timeout=30)
            if hog is not None:
                hog.kill()
                hog.wait()
        tag = "other core loaded" if loaded else "idle machine"
        m = re.search(
            r"stopping after (\d+) ticks: (\d+) ticks/s, late ticks (\d+), state-to-command "
            r"latency p50 (\S+) us, p99 (\S+) us",
            out,
        )
        if not m:
            row(f"real-time 1 kHz, {tag}: no summary", float("nan"), "", out[-120:])
            return
        ticks, rate, late, p50, p99 = m.groups()
        row(f"real-time 1 kHz, {tag}: rate", float(rate), "ticks/s", "1,000")
        row(f"real-time 1 kHz, {tag}: late ticks", float(late), f"of {ticks}", "0")
        row(f"real-time 1 kHz, {tag}: state->command p50", float(p50), "us", "")
        row(f"real-time 1 kHz, {tag}: state->command p99", float(p99), "us", "< 1,000")

    run(False)
    run(True)


SECTIONS: dict[str, Callable[[], None]] = {
    "model": bench_model,
    "control": bench_control,
    "graph": bench_graph,
    "load": bench_load,
}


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
    widths = [
        max(len(r[i]) for r in [("benchmark", "value", "unit", "goal"), *ROWS]) for i in range(4)
    ]
    header = ("benchmark", "value", "unit", "goal")
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    print("  ".join("-" * w for w in widths))
    for r in ROWS:
        print(
            "  ".join([r[0].ljust(widths[0]), r[1].rjust(widths[1]), r[2].ljust(widths[2]), r[3]])
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
