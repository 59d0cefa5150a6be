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

from conftest import random_arm, seed_arm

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
    """The end-effector rows (the first row of the task)."""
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
            world = Obstacles(seg[None], 0.05 * reach, infinite)
            task = ObstacleAvoidanceTask(1, 2, world, whole_arm=False)
            check_task_derivatives(task, arm, q, qd)
        at_end = closest_point(p, seg)[1]
        checked["end" if at_end else "interior"] += 1
    assert checked["interior"] > 5 and checked["end"] > 5, checked


def _point_segment(p, a, b):
    t = float(np.dot(p - a, b - a) / np.dot(b - a, b - a))
    return float(np.linalg.norm(p - (a + min(1.0, max(0.0, t)) * (b - a)))), t


def _link_pair_kind(a, b, seg):
    """Which pair is closest between link a-b and an obstacle segment, in plain numpy:
    0 a link end point against the obstacle's interior, 1 end point to end point,
    2 the link's interior against an obstacle end point; None where two pairs nearly
    tie or a pair is near the edge of its region (finite differences would straddle
    two formulas there), or where they nearly touch."""
    c, e = seg[:2], seg[2:]
    cands = []
    for p in (a, b):
        d, t = _point_segment(p, c, e)
        cands.append((d, 0 if 0.0 < t < 1.0 else 1, min(abs(t), abs(t - 1.0))))
    for p in (c, e):
        d, t = _point_segment(p, a, b)
        if 0.0 < t < 1.0:
            cands.append((d, 2, min(abs(t), abs(t - 1.0))))
    cands.sort()
    if cands[0][0] < 0.02 or cands[0][2] < 1e-3 or cands[1][0] - cands[0][0] < 1e-3:
        return None
    return cands[0][1]


def test_whole_arm_rows_derivatives_for_every_kind_of_closest_pair(rng):
    """Every link's rows against finite differences, for the three kinds of closest
    pair of two segments (end point to interior, end point to end point, interior to
    an obstacle end point: the link slides and turns past it)."""
    arm = random_arm(rng, 3)
    kinds = {0: 0, 1: 0, 2: 0}
    for _ in range(400):
        q, qd = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        P = arm.joint_positions(q)
        k = int(rng.integers(0, 3))
        c = P[k] + rng.uniform(0.0, 1.0) * (P[k + 1] - P[k]) + rng.uniform(-0.4, 0.4, 2)
        a = rng.normal(size=2)
        seg = np.concatenate([c - 0.25 * a, c + 0.25 * a])
        found = [_link_pair_kind(P[j], P[j + 1], seg) for j in range(3)]
        ee, t = _point_segment(P[3], seg[:2], seg[2:])
        if None in found or ee < 0.02 or min(abs(t), abs(t - 1.0)) < 1e-3:
            continue
        task = ObstacleAvoidanceTask(1, 2, Obstacles(seg[None], 0.05), 3, whole_arm=True)
        assert task.dim == 4  # the end effector, then links 1..3
        check_task_derivatives(task, arm, q, qd)
        for kind in found:
            kinds[kind] += 1
    assert min(kinds.values()) > 10, kinds


def test_whole_arm_distances_match_the_worlds_independent_geometry(rng):
    """The task's distances are the world's plain-numpy link distances."""
    arm = random_arm(rng, 3)
    for _ in range(50):
        q = rng.uniform(-3, 3, 3)
        segs = rng.uniform(-2.0, 2.0, (3, 4))
        world = Obstacles(segs, 0.05)
        task = ObstacleAvoidanceTask(1, 2, world, 3)
        state = ControlState.compute(arm, 0.0, q, np.zeros(3))
        d = task.value(state)
        P = arm.joint_positions(q)
        links = world.link_distances(P[None])[0]  # (N, k)
        crossing = links == 0.0
        np.testing.assert_allclose(d[:3], world.distances(P[3][None])[0], atol=1e-12)
        got = d[3:].reshape(3, 3)
        np.testing.assert_allclose(got[~crossing], links[~crossing], atol=1e-12)


def _one_link_below_wall(gap: float, margin: float = 0.0, qd: float = 0.0):
    """A one-link arm along +x (end effector at (1, 0)) and a wall ``gap`` above it."""
    arm = PlanarArm([1.0], [1.0], [0.5], [0.1], gravity=0.0)
    world = Obstacles(np.array([[0.0, gap, 2.0, gap]]), safety_distance=0.1)
    task = ObstacleAvoidanceTask(100.0, 20.0, world, 1, margin, whole_arm=False)
    return task, ControlState.compute(arm, 0.0, [0.0], [qd])


def test_obstacle_barrier_row_is_the_distance_along_the_normal_and_its_bound():
    """d, J_d = n^T J_p, and the least acceleration -kd d-dot - kp (d - beta - margin)."""
    task, state = _one_link_below_wall(0.3, margin=0.05, qd=0.5)  # moving up at 0.5 m/s
    assert task.value(state)[0] == pytest.approx(0.3)
    t = task.evaluate(state, task.hold_reference(state))
    # the normal points away from the wall (-y); raising the link (q up) closes the gap
    np.testing.assert_allclose(t.J, [[-1.0]])
    assert t.error[0] == pytest.approx(0.15 - 0.3)  # d_b - d: negative outside the barrier
    ddot = (t.J @ state.qd)[0]
    assert ddot == pytest.approx(-0.5)  # approaching: the distance shrinks
    assert t.acceleration[0] == pytest.approx(-20.0 * ddot - 100.0 * (0.3 - 0.15))


@pytest.mark.parametrize(("kp", "kd"), [(100.0, 19.9), (0.0, 10.0), (200.0, 28.0)])
def test_obstacle_barrier_rejects_underdamped_gains(kp, kd):
    """An underdamped bound (kd^2 < 4 kp) lets the distance overshoot: rejected."""
    world = Obstacles(np.array([[0.0, 1.0, 1.0, 1.0]]), 0.1)
    with pytest.raises(ParamError, match="kd\\^2 >= 4 kp"):
        ObstacleAvoidanceTask(kp, kd, world)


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
            lambda: ObstacleAvoidanceTask(1, 2, Obstacles(np.array([[0, 0, 1, 1.0]])), 3, -0.1),
            "margin",
        ),
        (lambda: ObstacleAvoidanceTask(1, 2, Obstacles(np.zeros((0, 4)))), "obstacles.segments"),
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
    """Register a task written in Python (no kernel) and it is configurable, stackable
    and evaluated by the stack: as the only level of a redundant arm it gets exactly
    the acceleration it asks for, and the command is the one a hand computation gives."""
    from arm_control.tasks.base import Task
    from arm_msgs_py.reference import Reference

    class ElbowTask(Task):
        name = "elbow"
        summary = "elbow angle"
        default_kp, default_kd = 7.0, 3.0
        coordinates = ("joint2",)

        @classmethod
        def from_params(cls, p, arm, world):
            return cls(cls.param(p, "kp"), cls.param(p, "kd"))

        def value(self, state):
            return state.q[1:2].copy()

        def jacobian(self, state):
            J = np.zeros((1, state.n))
            J[0, 1] = 1.0
            return J

        def jacobian_dot_qdot(self, state):
            return np.zeros(1)

    monkeypatch.setitem(TASKS, "elbow", ElbowTask)
    ctrl = Controller.from_params(
        {"task_stack": ["elbow"], "tasks.elbow.kp": 9.0, "tasks.elbow.kd": 4.0},
        strict=False,
    )
    assert ctrl.stack.names == ("elbow",) and ctrl.stack.tasks[0].kp == 9.0
    q, qd = np.array([0.2, -0.3, 0.4]), np.array([0.1, 0.5, -0.2])
    ref = Reference(("joint2",), np.array([0.5]), np.array([0.2]), np.array([1.0]))
    out = ctrl.update(0.0, q, qd, ref)
    assert out.fallback is None and out.held == ()
    # Xdd_ref = xdd + kp (x - q2) + kd (xd - qd2) = 1 + 9 * 0.8 + 4 * (-0.3) = 7.0
    np.testing.assert_allclose(out.result.columns()[0], [0.8])
    np.testing.assert_allclose(out.result.columns()[2], [7.0])
    # the arm obeys: A^-1 (tau - b) has joint 2 accelerating at exactly 7.0 rad/s^2
    state = ControlState.compute(ctrl.arm, 0.0, q, qd)
    qdd = ctrl.arm.forward_dynamics(q, qd, out.tau)
    assert qdd[1] == pytest.approx(7.0, abs=1e-9)
    # the torque is the operational-space law for one row: b + J^T Lambda Xdd_ref
    J = np.array([[0.0, 1.0, 0.0]])
    lam = 1.0 / (J @ state.A_inv @ J.T)[0, 0]
    np.testing.assert_allclose(out.tau, state.terms.b + J[0] * lam * 7.0, atol=1e-9)


def test_each_registered_task_is_built_from_its_parameters():
    """from_params reads the task's own parameters (a changed value reaches the task)."""
    world = Obstacles(np.array([[0.0, 1.0, 1.0, 1.0]]), 0.2)
    for name, cls in TASKS.items():
        p = {s.name: s.default for s in cls.parameters()}
        # the arm's joint limits, for the task that needs them
        p.update({"arm.joint_lower_limits": [-1.0] * 3, "arm.joint_upper_limits": [1.0] * 3})
        p[f"tasks.{name}.kp"] = 12.5
        p[f"tasks.{name}.kd"] = 7.5
        task = cls.from_params(p, seed_arm(), world)
        assert (task.kp, task.kd) == (12.5, 7.5), name
    obstacle = ObstacleAvoidanceTask.from_params(
        {
            "tasks.obstacle.kp": 1.0,
            "tasks.obstacle.kd": 2.0,
            "tasks.obstacle.margin": 0.3,
            "tasks.obstacle.whole_arm": False,
        },
        seed_arm(),
        world,
    )
    assert obstacle.barrier_distance == pytest.approx(0.5)
    assert obstacle.coordinates == ("obstacle1",)
