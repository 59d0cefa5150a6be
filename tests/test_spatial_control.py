"""The task stack on a spatial arm, closed loop against MuJoCo's integration of the arm's
own URDF (it shares no dynamics code with the controller's Pinocchio model): the Franka
Panda's hand reaches a goal pose, position and orientation, with a posture below it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_spatial_arm import ARMS

from arm_control import so3
from arm_control.controller import Controller, build_stack
from arm_control.errors import ParamError
from arm_control.tasks.operational import FrameTask
from arm_msgs_py.reference import Reference
from arm_sim.spatial_arm import SpatialArm
from arm_sim.spatial_mujoco import SpatialMujocoPhysics
from arm_sim.world import Obstacles

Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])


@pytest.fixture(scope="module")
def panda():
    return SpatialArm(**ARMS["panda"])


def controller(panda, stack=("operational", "posture")):
    p = Controller.check({"task_stack": list(stack), "tasks.posture.target": Q0.tolist()})
    return Controller(panda, build_stack(p, panda, Obstacles.from_params({})), p)


def test_the_stack_of_a_spatial_arm_is_built_from_its_coordinates(panda):
    ctrl = controller(panda, ("operational", "orientation", "posture", "joint"))
    op, ori, _, joint = ctrl.stack.tasks
    assert isinstance(op, FrameTask) and op.coordinates == ("x", "y", "z", "rx", "ry", "rz")
    assert ori.coordinates == ("rx", "ry", "rz")
    assert joint.coordinates == panda.joint_names
    with pytest.raises(ParamError, match="rx, ry and rz together"):
        FrameTask(1.0, 2.0, ["x", "rz"], panda.coordinates)
    with pytest.raises(ParamError, match="expected distinct names"):
        FrameTask(1.0, 2.0, ["theta"], panda.coordinates)


def test_the_frame_tasks_error_and_rows_are_the_pose_error_on_so3(panda, rng):
    ctrl = controller(panda, ("operational",))
    task = ctrl.stack.tasks[0]
    state = ctrl.update(0.0, Q0, np.zeros(7)).state
    p, R = panda.frame_pose(Q0)
    r_goal = so3.log(so3.exp([0.0, 0.3, 0.0]) @ R)
    ref = Reference.at_rest(task.coordinates, [*(p + [0.01, 0.0, 0.0]), *r_goal])
    e = task.error(state, ref)
    np.testing.assert_allclose(e, [0.01, 0.0, 0.0, 0.0, 0.3, 0.0], atol=1e-12)
    terms = task.evaluate(state, ref)
    np.testing.assert_allclose(terms.J, panda.jacobian(Q0), atol=1e-12)
    np.testing.assert_allclose(terms.acceleration, task.kp * e, atol=1e-9)  # at rest


def quintic(t: float, T: float) -> tuple[float, float, float]:
    """s, s-dot, s-ddot of the rest-to-rest quintic from 0 to 1 over T."""
    u = min(max(t / T, 0.0), 1.0)
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    sd = (30 * u**2 - 60 * u**3 + 30 * u**4) / T if t < T else 0.0
    sdd = (60 * u - 180 * u**2 + 120 * u**3) / T**2 if t < T else 0.0
    return s, sd, sdd


@pytest.mark.parametrize("turn_deg", [20.0, 60.0])
def test_the_hand_follows_a_pose_path_and_reaches_its_goal_closed_loop(panda, turn_deg):
    """The pose moves along a quintic (the origin on a line, the orientation about one
    world axis: ``R(t) = exp(s(t) e) R0``, ``omega = s-dot e``); the plant is MuJoCo's."""
    ctrl = controller(panda)
    plant = SpatialMujocoPhysics(panda, dt=1e-3, substeps=2)
    plant.reset(Q0)
    p0, R0 = panda.frame_pose(Q0)
    axis = np.array([1.0, 1.0, 0.5]) / 1.5
    e = math.radians(turn_deg) * axis
    dp = np.array([-0.05, -0.1, 0.0])  # well inside the reach (the wrist far from stretched)
    T, worst = 1.5, 0.0
    for k in range(3000):
        t = k * 1e-3
        s, sd, sdd = quintic(t, T)
        pos = [*(p0 + s * dp), *so3.log(so3.exp(s * e) @ R0)]
        ref = Reference(("x", "y", "z", "rx", "ry", "rz"), np.array(pos),
                        np.array([*(sd * dp), *(sd * e)]), np.array([*(sdd * dp), *(sdd * e)]))  # fmt: skip
        out = ctrl.update(t, plant.q, plant.qd, ref)
        assert out.result is not None  # never the fallback
        plant.advance(out.tau)
        p, R = panda.frame_pose(plant.q)
        worst = max(worst, float(np.linalg.norm(p - (p0 + quintic(t + 1e-3, T)[0] * dp))))
    R_goal = so3.exp(e) @ R0
    p, R = panda.frame_pose(plant.q)
    assert np.linalg.norm(p - (p0 + dp)) < 1e-3  # [m]
    assert math.degrees(np.linalg.norm(so3.log(R_goal @ R.T))) < 0.1
    assert np.max(np.abs(plant.qd)) < 1e-2  # at rest
    assert worst < 5e-3  # tracked along the way


def test_the_panda_scenario_offline_its_metrics_and_figures(tmp_path, capsys):
    """config/scenarios/panda_reach.yaml offline: the hand where the trajectory is at
    that time, ``--json`` with final_ee x_m, y_m, z_m, and the 3D figures (top and side
    views of the path, the pose error in mm and degrees)."""
    import json
    from pathlib import Path

    from arm_control.metrics import compute_metrics
    from arm_control.offline import main as offline_main
    from arm_control.offline import run_scenario
    from arm_control.plots import plot_run
    from arm_sim.scenario import load_scenario

    path = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "panda_reach.yaml"
    data = run_scenario(load_scenario(path), duration=0.5)
    assert data.ee.shape == (501, 6)
    desired = np.array([data.setpoint[c][-1, 0] for c in ("x", "y", "z")])
    assert np.linalg.norm(data.ee[-1, :3] - desired) < 1e-3  # tracking, mid-path
    e = compute_metrics(data)["final_ee"]
    assert [e["x_m"], e["y_m"], e["z_m"]] == pytest.approx(data.ee[-1, :3].tolist(), abs=1e-6)
    assert offline_main([str(path), "--duration", "0.2", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert {"x_m", "y_m", "z_m", "rotation_vector_rad"} <= set(printed["final_ee"])
    names = {p.name for p in plot_run(data, tmp_path)}
    assert {"path.png", "pose_error.png", "operational.png"} <= names, names
