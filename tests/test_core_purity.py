"""The core (model, physics, trajectories, tasks, stack, offline runner) imports numpy only."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = [
    "arm_sim.model",
    "arm_sim.physics",
    "arm_sim.params",
    "arm_sim.scenario",
    "arm_control.trajectories",
    "arm_control.tasks",
    "arm_control.stack",
    "arm_control.controller",
    "arm_control.setpoints",
    "arm_control.offline",
    "arm_control.metrics",
]


def test_core_does_not_import_rclpy():
    code = (
        "import sys, importlib\n"
        f"for m in {CORE!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'rosidl_runtime_py', 'sensor_msgs', 'std_msgs', 'matplotlib'))\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        str(ROOT / "src" / p) for p in ("arm_msgs_py", "arm_sim", "arm_control")
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert res.returncode == 0, res.stdout + res.stderr
