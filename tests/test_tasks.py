"""Each task's Jacobian and J-dot qd against finite differences of its own coordinates,
through what the stack calls (``evaluate``), and the registry that builds the tasks."""

from __future__ import annotations

import numpy as np
import pytest

from arm_control.controller import CONTROL_LAW_PARAMS, Controller
from arm_control.errors import InvalidGain, ParamError, UnknownTask
from arm_control.state import ControlState
from arm_control.tasks import (
    TASKS,
    JointPostureTask,
    JointTask,
    ObstacleAvoidanceTask,
    OperationalTask,
    OrientationTask,
    task_class,
)
from arm_sim.model import PlanarArm
from arm_sim.world import Obstacles, closest_point

from conftest import random_arm

EPS = 1e-6


def check_task_derivatives(task, arm, q, qd):
    def state(x, v=qd):
        return ControlState.compute(arm, 0.0, x, v)

    def evaluated_J(x):
        st = state(x)
        return task.evaluate(st, task.hold_reference(st)).J

    s = state(q)
    fd = np.stack(
        [
            (task.value(state(q + EPS * e)) - task.value(state(q - EPS * e))) / (2 * EPS)
            for e in np.eye(arm.n)
        ],
        axis=1,
    )
    terms = task.evaluate(s, task.hold_reference(s))  # what the stack uses
    np.testing.assert_allclose(terms.J, fd, atol=1e-6)
    np.testing.assert_allclose(task.jacobian(s), fd, atol=1e-6)
    jdot = (evaluated_J(q + EPS * qd) - evaluated_J(q - EPS * qd)) @ qd / (2 * EPS)
    np.testing.assert_allclose(terms.Jdot_qd, jdot, atol=1e-5)
    np.testing.assert_allclose(task.jacobian_dot_qdot(s), jdot, atol=1e-5)


@pytest.mark.parametrize("n", [2, 3, 5])
def test_joint_operational_orientation_posture_derivatives(n, rng):
    arm = random_arm(rng, n)
    tasks = [
        JointTask(n, 1, 1),
        JointPostureTask(n, 1, 1),
        OperationalTask(1, 1),
        OperationalTask(1, 1, ["x", "y"]),
        OperationalTask(1, 1, ["y", "theta"]),
        OrientationTask(1, 1),
    ]
    for _ in range(4):
        q, qd = rng.uniform(-3, 3, n), rng.uniform(-2, 2, n)
        for task in tasks:
            check_task_derivatives(task, arm, q, qd)


def test_obstacle_derivatives_inside_the_segment_and_at_its_ends(rng):
    arm = random_arm(rng, 3)
    reach = arm.link_lengths.sum()
    checked = {"interior": 0, "end": 0}
    for _ in range(60):
        q, qd = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        p = arm.forward_kinematics(q)[1:]
        # a short segment near the end effector, so both regions occur
        c = p + rng.uniform(-0.3, 0.3, 2)
        a = rng.normal(size=2)
        seg = np.concatenate([c - 0.2 * a, c + 0.2 * a])
        if np.linalg.norm(p - closest_point(p, seg)[0]) < 0.02:
            continue
        for infinite in (False, True):
            task = ObstacleAvoidanceTask(1, 1, Obstacles(seg[None], 0.05 * reach, infinite), 0.1)
            check_task_derivatives(task, arm, q, qd)
        at_end = closest_point(p, seg)[1]
        checked["end" if at_end else "interior"] += 1
    assert checked["interior"] > 5 and checked["end"] > 5, checked


def _one_link_below_wall(gap: float, margin: float = 0.2):
    """A one-link arm along +x (end effector at (1, 0)) and a wall ``gap`` above it."""
    arm = PlanarArm([1.0], [1.0], [0.5], [0.1], gravity=0.0)
    world = Obstacles(np.array([[0.0, gap, 2.0, gap]]), safety_distance=0.1)
    task = ObstacleAvoidanceTask(100.0, 10.0, world, activation_margin=margin)
    return task, ControlState.compute(arm, 0.0, [0.0], [0.0])


def test_obstacle_distance_normal_and_activation():
    """Off beyond beta + margin, smoothly on, fully on at beta + margin / 2 (the task's own
    evaluation, the one the stack uses)."""
    for gap, expected in ((0.35, 0.0), (0.3, 0.0), (0.275, 0.15625), (0.25, 0.5), (0.2, 1.0)):
        task, state = _one_link_below_wall(gap)
        assert task.value(state)[0] == pytest.approx(gap)
        terms = task.evaluate(state, task.hold_reference(state))
        # the normal points away from the wall (-y); raising the link (q up) closes the gap
        np.testing.assert_allclose(terms.J, [[-1.0]])
        assert terms.activation[0] == pytest.approx(expected), gap
        np.testing.assert_allclose(task.activation(state), terms.activation)
    task, state = _one_link_below_wall(0.15)
    assert task.activation_distance == pytest.approx(0.3)
    assert task.evaluate(state, task.fixed_reference).activation[0] == 1.0


def test_obstacle_pushes_out_along_the_normal_and_damps():
    """dd_ref = 2 kp (d* - d) - kd d-dot: positive (away) when inside d*, damping opposes approach."""
    arm = PlanarArm([1.0], [1.0], [0.5], [0.1], gravity=0.0)
    # one link along +x, end effector at (1, 0); wall y = 0.2 above it
    world = Obstacles(np.array([[0.0, 0.2, 2.0, 0.2]]), safety_distance=0.1)
    task = ObstacleAvoidanceTask(50.0, 5.0, world, activation_margin=0.2)
    s = ControlState.compute(arm, 0.0, [0.0], [0.5])  # moving up, towards the wall at 0.5 m/s
    t = task.evaluate(s, task.hold_reference(s))
    assert t.error[0] == pytest.approx(0.3 - 0.2)
    ddot = t.J @ s.qd
    assert ddot[0] == pytest.approx(-0.5)  # approaching: distance shrinking
    assert t.acceleration[0] == pytest.approx(2 * 50.0 * 0.1 + 5.0 * 0.5)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), 1e9, "fast"])
def test_bad_gains_are_rejected(bad):
    with pytest.raises(InvalidGain, match="kp"):
        JointTask(3, bad, 1.0)
    with pytest.raises(InvalidGain, match="kd"):
        OperationalTask(1.0, bad)


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: OperationalTask(1, 1, ["x", "z"]), "coordinates"),
        (lambda: OperationalTask(1, 1, []), "coordinates"),
        (lambda: JointPostureTask(3, 1, 1, [0.0, 0.0]), "target"),
        (lambda: Obstacles.from_params({"obstacles.segments": [0, 0, 1]}), "segments"),
        (lambda: Obstacles.from_params({"obstacles.segments": [0, 0, 0, 0]}), "equal end points"),
        (
            lambda: Obstacles.from_params(
                {"obstacles.segments": [0, 0, 1, 1], "obstacles.safety_distance": -0.1}
            ),
            "safety_distance",
        ),
        (
            lambda: ObstacleAvoidanceTask(1, 1, Obstacles(np.array([[0, 0, 1, 1.0]])), 0.0),
            "activation_margin",
        ),
        (lambda: ObstacleAvoidanceTask(1, 1, Obstacles(np.zeros((0, 4)))), "obstacles.segments"),
    ],
)
def test_bad_task_configuration_is_rejected(factory, match):
    with pytest.raises(ParamError, match=match):
        factory()


def test_the_registry_is_the_controllers_parameter_table():
    """Every registered task's parameters, and nothing task-specific beyond them."""
    law = {s.name for s in CONTROL_LAW_PARAMS}
    from_tasks = {s.name for cls in TASKS.values() for s in cls.parameters()}
    assert from_tasks <= law
    assert {n for n in law if n.startswith("tasks.")} == from_tasks
    for name, cls in TASKS.items():
        assert cls.name == name
        assert {f"tasks.{name}.kp", f"tasks.{name}.kd"} <= {s.name for s in cls.parameters()}
    with pytest.raises(UnknownTask, match="known tasks"):
        task_class("flying")


def test_a_new_task_is_one_class_and_one_registry_line(monkeypatch):
    """Register a task and it is configurable and stackable through the controller."""

    class ElbowTask(JointTask):
        name = "elbow"
        summary = "elbow angle"
        default_kp, default_kd = 7.0, 3.0

        @classmethod
        def from_params(cls, p, n, world):
            task = cls(n, cls.param(p, "kp"), cls.param(p, "kd"))
            task.coordinates = ("joint2",)
            return task

    monkeypatch.setitem(TASKS, "elbow", ElbowTask)
    ctrl = Controller.from_params(
        {"task_stack": ["elbow"], "tasks.elbow.kp": 9.0},
        strict=False,
    )
    assert ctrl.stack.names == ("elbow",) and ctrl.stack.tasks[0].kp == 9.0


def test_each_registered_task_is_built_from_its_parameters():
    """from_params reads the task's own parameters (a changed value reaches the task)."""
    world = Obstacles(np.array([[0.0, 1.0, 1.0, 1.0]]), 0.2)
    for name, cls in TASKS.items():
        p = {s.name: s.default for s in cls.parameters()}
        p[f"tasks.{name}.kp"] = 12.5
        p[f"tasks.{name}.kd"] = 3.5
        task = cls.from_params(p, 3, world)
        assert (task.kp, task.kd) == (12.5, 3.5), name
    obstacle = ObstacleAvoidanceTask.from_params(
        {
            "tasks.obstacle.kp": 1.0,
            "tasks.obstacle.kd": 1.0,
            "tasks.obstacle.activation_margin": 0.3,
        },
        3,
        world,
    )
    assert obstacle.activation_distance == pytest.approx(0.5)
