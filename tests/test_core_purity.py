"""The core (model, physics, kernels, trajectories, tasks, stack, the protocol cores,
offline runner) imports numpy and numba only: never ROS."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = [
    "arm_sim.model",
    "arm_sim.physics",
    "arm_sim.arm_params",
    "arm_sim.simulator_params",
    "arm_sim.recorder_params",
    "arm_sim.bridge_params",
    "arm_sim.bringup_params",
    "arm_sim.world",
    "arm_sim.registry",
    "arm_sim.scenario",
    "arm_sim.kernels",
    "arm_sim.jit",
    "arm_sim.stepping",
    "arm_sim.deadline",
    "arm_msgs_py.handoff",
    "arm_msgs_py.cdr",
    "arm_msgs_py.names",
    "arm_msgs_py.reference",
    "arm_msgs_py.parse",
    "arm_msgs_py.diagnostics",
    "arm_msgs_py.qos",
    "arm_msgs_py.paramspec",
    "arm_control.trajectories",
    "arm_control.tasks",
    "arm_control.stack",
    "arm_control.controller",
    "arm_control.setpoints",
    "arm_control.setpoint_buffer",
    "arm_control.schedule",
    "arm_control.control_loop",
    "arm_control.composed",
    "arm_control.kernels",
    "arm_control.controller_params",
    "arm_control.trajectory_params",
    "arm_control.offline",
    "arm_control.metrics",
]
# reading, recovering and writing bags needs rosbags and mcap, not ROS
BAGS = ["arm_sim.bagwriter", "arm_sim.bagtools", "arm_control.bagdata"]


def _imports_ros(modules, also=()):
    code = (
        "import sys, importlib\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        f"{('rclpy', 'rosidl_runtime_py', 'sensor_msgs', 'std_msgs', *also)!r})\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        str(ROOT / "src" / p) for p in ("arm_msgs_py", "arm_sim", "arm_control")
    )
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )


def test_core_does_not_import_rclpy():
    res = _imports_ros(CORE, also=("matplotlib",))
    assert res.returncode == 0, res.stdout + res.stderr


def test_bag_writing_recovery_and_reading_do_not_import_rclpy():
    res = _imports_ros(BAGS)
    assert res.returncode == 0, res.stdout + res.stderr


def test_the_purity_check_can_fail():
    res = _imports_ros(["arm_msgs_py.convert"])
    assert res.returncode == 1 and "sensor_msgs" in res.stdout
