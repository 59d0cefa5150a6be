"""Properties of the prioritized task stack on seeded random arms and states."""

from __future__ import annotations

import numpy as np
import pytest

from arm_control.controller import Controller
from arm_control.errors import ParamError, UnknownTask
from arm_control.stack import TaskStack, damped_pinv_psd
from arm_control.state import ControlState
from arm_control.tasks import (
    JointPostureTask,
    JointTask,
    ObstacleAvoidanceTask,
    OperationalTask,
    OrientationTask,
    Reference,
)
from arm_sim.world import Obstacles

from conftest import random_arm, seed_arm


def random_refs(stack, state, rng):
    refs = {}
    for task in stack.tasks:
        m = task.dim
        refs[task.name] = Reference(
            task.coordinates,
            task.value(state) + rng.normal(scale=0.3, size=m),
            rng.normal(size=m),
            rng.normal(size=m),
        )
    return refs


def accelerations(state, tau):
    return state.A_inv @ (tau - state.terms.b)


def stacks(n):
    return [
        [OrientationTask(100, 20), JointPostureTask(n, 25, 10)],
        [OperationalTask(100, 20, ["x", "y"]), JointPostureTask(n, 25, 10)],
        [
            OrientationTask(50, 10),
            OperationalTask(100, 20, ["x", "y"]),
            JointPostureTask(n, 25, 10),
        ],
        [OperationalTask(100, 20, ["y"]), OrientationTask(50, 10), JointTask(n, 10, 5)],
    ]


@pytest.mark.parametrize("n", [3, 4, 6])
def test_lower_levels_never_change_a_higher_levels_acceleration(n, rng):
    """J_k A^-1 tau_lower = 0 for every level k and all levels below it."""
    arm = random_arm(rng, n)
    for tasks in stacks(n):
        stack = TaskStack(tasks)
        for _ in range(5):
            state = ControlState.compute(arm, 0.0, rng.uniform(-2, 2, n), rng.uniform(-1, 1, n))
            res = stack.compute(state, random_refs(stack, state, rng))
            for k, task in enumerate(stack.tasks):
                lower = sum((lv.torque for lv in res.levels[k + 1 :]), np.zeros(n))
                J = task.jacobian(state)
                scale = 1.0 + np.abs(lower).max()
                np.testing.assert_allclose(J @ state.A_inv @ lower, 0.0, atol=1e-9 * scale)


def test_each_level_gets_its_acceleration_when_the_levels_fit(rng):
    """theta (1 row) and x, y (2 rows) on three joints: both met exactly, highest first."""
    arm = random_arm(rng, 3)
    stack = TaskStack([OrientationTask(100, 20), OperationalTask(100, 20, ["x", "y"])])
    for _ in range(10):
        q = rng.uniform(-2, 2, 3)
        q[1] = rng.choice([-1, 1]) * rng.uniform(0.3, 2.5)  # away from the stretched singularity
        q[2] = rng.choice([-1, 1]) * rng.uniform(0.3, 2.5)
        state = ControlState.compute(arm, 0.0, q, rng.uniform(-1, 1, 3))
        res = stack.compute(state, random_refs(stack, state, rng))
        qdd = accelerations(state, res.tau)
        for task, level in zip(stack.tasks, res.levels):
            Xdd = task.jacobian(state) @ qdd + task.jacobian_dot_qdot(state)
            np.testing.assert_allclose(Xdd, level.acceleration, atol=1e-8)


def test_one_level_joint_stack_is_the_seeds_q2_law(rng):
    arm = random_arm(rng, 3)
    stack = TaskStack([JointTask(3, 100, 20)])
    for _ in range(5):
        state = ControlState.compute(arm, 0.0, rng.uniform(-3, 3, 3), rng.uniform(-1, 1, 3))
        refs = random_refs(stack, state, rng)
        r = refs["joint"]
        qdd_ref = r.acceleration + 100 * (r.position - state.q) + 20 * (r.velocity - state.qd)
        tau = stack.compute(state, refs).tau
        np.testing.assert_allclose(
            tau, state.terms.A @ qdd_ref + state.terms.b, rtol=1e-10, atol=1e-9
        )


def test_one_level_full_operational_stack_is_the_seeds_q3_law(rng):
    arm = random_arm(rng, 3)
    stack = TaskStack([OperationalTask(100, 20)])
    for _ in range(5):
        q = np.array([rng.uniform(-3, 3), rng.uniform(0.4, 2.5), rng.uniform(-2.5, -0.4)])
        state = ControlState.compute(arm, 0.0, q, rng.uniform(-1, 1, 3))
        refs = random_refs(stack, state, rng)
        r = refs["operational"]
        t = state.terms
        Xdd_ref = r.acceleration + 100 * (r.position - t.X) + 20 * (r.velocity - t.J @ state.qd)
        expected = t.A @ np.linalg.pinv(t.J) @ (Xdd_ref - t.Jdot_qd) + t.b
        np.testing.assert_allclose(stack.compute(state, refs).tau, expected, rtol=1e-8, atol=1e-8)


def test_torques_stay_bounded_at_and_near_the_stretched_singularity():
    """The arm straight along x with the full [theta, x, y] task asked to reach beyond it."""
    arm = seed_arm()
    stack = TaskStack([OperationalTask(100, 20)])
    unreachable = Reference.at_rest(("theta", "x", "y"), [0.0, 3.5, 0.2])
    peaks = []
    for eps in (1e-1, 1e-2, 1e-3, 1e-4, 1e-6, 0.0):
        state = ControlState.compute(arm, 0.0, [0.0, eps, -eps], [0.0, 0.0, 0.0])
        tau = stack.compute(state, {"operational": unreachable}).tau
        assert np.all(np.isfinite(tau))
        peaks.append(np.abs(tau - state.terms.b).max())
    assert max(peaks) < 2000.0, peaks


def test_obstacle_activation_blends_in_without_a_torque_jump():
    """Walk the end effector towards a wall through the whole activation band: the
    torque is continuous (its largest change halves when the step halves)."""
    arm = seed_arm()
    tasks = [
        ObstacleAvoidanceTask(200, 30, Obstacles(np.array([[0.5, 1.9, 3.0, 1.9]]), 0.1), 0.1),
        OperationalTask(100, 20, ["x", "y"]),
        JointPostureTask(3, 10, 6),
    ]
    stack = TaskStack(tasks)
    goal = Reference.at_rest(("x", "y"), [1.6, 2.0])
    q = np.array([-0.2, 1.0, 0.3])
    qd = np.array([0.3, -0.2, 0.4])
    J_dir = np.linalg.pinv(arm.jacobian(q)[1:]) @ np.array([0.0, 1.0])  # move the end effector up

    def walk(samples):
        taus, hs, strict = [], [], []
        for s in np.linspace(0.0, 0.36, samples):
            state = ControlState.compute(arm, 0.0, q + s * J_dir, qd)
            refs = {
                "obstacle": tasks[0].hold_reference(state),
                "operational": goal,
                "posture": tasks[2].hold_reference(state),
            }
            res = stack.compute(state, refs)
            taus.append(res.tau)
            hs.append(res.levels[0].activation[0])
            if hs[-1] == 1.0:  # fully on: the repulsion gets exactly the acceleration it asks
                terms = tasks[0].evaluate(state, refs["obstacle"])
                qdd = state.A_inv @ (res.tau - state.terms.b)
                strict.append(terms.J @ qdd + terms.Jdot_qd - res.levels[0].acceleration)
        return np.array(taus), np.array(hs), np.array(strict)

    taus, hs, strict = walk(1201)
    assert hs[0] == 0.0 and hs.max() == 1.0  # the walk crosses the whole band
    assert len(strict) > 10
    np.testing.assert_allclose(strict, 0.0, atol=1e-8)
    coarse = np.abs(np.diff(taus, axis=0)).max()
    fine = np.abs(np.diff(walk(2401)[0], axis=0)).max()
    assert coarse < 2.0, f"largest torque change between neighbouring poses {coarse:.3f} N m"
    assert fine < 0.6 * coarse, (fine, coarse)


def test_damped_pinv_is_exact_away_from_singularity_and_bounded_near_it(rng):
    B = rng.normal(size=(3, 3))
    M = B @ B.T + np.eye(3)
    inv, rank = damped_pinv_psd(M, 1e-3)
    np.testing.assert_allclose(inv, np.linalg.inv(M), rtol=1e-10)
    assert rank == 3
    v = rng.normal(size=3)
    singular = np.outer(v, v)  # rank one
    inv, rank = damped_pinv_psd(singular, 1e-3)
    assert rank == 1
    np.testing.assert_allclose(inv, np.linalg.pinv(singular), rtol=1e-6, atol=1e-9)
    vals = [damped_pinv_psd(np.array([[s]]), 1e-3)[0][0, 0] for s in np.linspace(0, 2e-3, 201)]
    assert max(vals) < 2e3 and np.all(np.abs(np.diff(vals)) < 50.0)


def test_stack_rejects_empty_and_duplicate_levels():
    with pytest.raises(ParamError, match="at least one"):
        TaskStack([])
    with pytest.raises(ParamError, match="once"):
        TaskStack([JointTask(3, 1, 1), JointTask(3, 1, 1)])


def test_controller_reconfigure_is_atomic_and_rejects_with_reasons():
    ctrl = Controller.from_params({"task_stack": ["orientation", "posture"]})
    before = ctrl.stack
    for change, match in (
        ({"task_stack": ["orientation", "flying"]}, "unknown task"),
        ({"task_stack": []}, "at least one"),
        ({"tasks.posture.kp": -1.0}, "tasks.posture.kp"),
        ({"tasks.joint.kd": float("nan")}, "tasks.joint.kd"),
        ({"task_stack": ["obstacle"]}, "obstacles.segments"),
        ({"obstacles.segments": [0.0, 1.0, 2.0]}, "segments"),
        ({"arm.link_lengths": [1.0, 1.0, 2.0]}, "arm.link_lengths'\\]: read-only"),
        ({"task_stack": ["posture"], "tasks.orientation.kp": float("inf")}, "orientation.kp"),
        ({"tasks.operational.coordinates": ["x", "q"]}, "coordinates"),
    ):
        with pytest.raises(ParamError, match=match):
            ctrl.reconfigure(change)
        assert ctrl.stack is before
    with pytest.raises(UnknownTask):
        ctrl.reconfigure({"task_stack": ["jointt"]})
    ctrl.reconfigure({"task_stack": ["operational"], "tasks.operational.kp": 50.0})
    assert ctrl.stack.names == ("operational",)
    assert ctrl.stack.tasks[0].kp == 50.0


def test_controller_holds_the_pose_when_the_setpoint_lacks_the_tasks_coordinates():
    ctrl = Controller.from_params(
        {"task_stack": ["operational"], "tasks.operational.coordinates": ["x", "y"]}
    )
    q = np.array([0.3, 0.8, -0.4])
    out = ctrl.update(0.0, q, np.zeros(3), Reference.at_rest(("joint1",), [1.0]))
    assert out.held == ("operational",)
    # holding where it is, at rest: the torque only compensates gravity
    np.testing.assert_allclose(out.tau, out.state.terms.b, atol=1e-9)
    out = ctrl.update(0.001, q, np.zeros(3), Reference.at_rest(("x", "y"), [1.0, 1.0]))
    assert out.held == ()


@pytest.mark.parametrize("m", [2, 3, 4, 6])
def test_damped_pinv_matches_numpys_eigendecomposition(m, rng):
    """The compiled Jacobi eigensolver against LAPACK (numpy), on full-rank, nearly
    singular and exactly singular symmetric PSD matrices of several sizes."""
    eps = 1e-3
    for scales in ([1.0] * m, [1.0] * (m - 1) + [5e-4], [1.0] * (m - 1) + [0.0]):
        Q, _ = np.linalg.qr(rng.normal(size=(m, m)))
        s = np.array(scales) * rng.uniform(0.5, 2.0, m)
        M = (Q * s) @ Q.T
        M = 0.5 * (M + M.T)
        w, V = np.linalg.eigh(M)
        damped = [
            1.0 / x
            if x >= eps
            else (x / (x * x + (1 - (x / eps) ** 2) * eps * eps) if x > 0 else 0.0)
            for x in w
        ]
        expected = (V * damped) @ V.T
        inv, rank = damped_pinv_psd(M, eps)
        np.testing.assert_allclose(inv, expected, atol=1e-6 * max(1.0, np.abs(expected).max()))
        assert rank == int(np.sum(w >= eps))


def _round_obstacle(center, radius, segments):
    a = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    pts = np.column_stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)])
    return np.concatenate([pts[:-1], pts[1:]], axis=1).ravel().tolist()


def test_a_stack_that_cannot_be_evaluated_falls_back_to_the_safe_torque_never_raises():
    """A round obstacle of 64 segments right by the end effector makes many rows partly
    active at once, more than the blend takes: update() does not raise (nothing reaches a
    callback); it commands the documented fallback g(q) - D qd and says why."""
    q = np.radians([-40.0, 60.0, 30.0])
    qd = np.array([0.3, -0.2, 0.1])
    arm_params = {
        "arm.link_lengths": [1.0, 1.0, 1.0],
        "arm.link_masses": [1.0, 1.0, 1.0],
        "arm.com_fractions": [0.5, 0.5, 0.5],
        "arm.link_inertias": [1.0 / 12.0] * 3,
    }
    probe = Controller.from_params(arm_params)
    ee = probe.arm.forward_kinematics(q)[1:]
    # the end effector 0.15 m from the circle: inside beta + margin of many segments
    segs = _round_obstacle(ee + np.array([0.0, 0.45]), 0.3, 64)
    ctrl = Controller.from_params(
        {
            **arm_params,
            "task_stack": ["obstacle", "operational", "posture"],
            "tasks.operational.coordinates": ["x", "y"],
            "obstacles.segments": segs,
            "obstacles.safety_distance": 0.05,
            "tasks.obstacle.activation_margin": 0.2,
            "fallback_damping": 3.0,
        }
    )
    out = ctrl.update(0.0, q, qd, None)
    h = ctrl.stack.tasks[0].activation(out.state)
    assert np.sum((h > 0.0) & (h < 1.0)) > 6  # the case really is beyond the blend
    assert out.fallback is not None and "partly active" in out.fallback
    assert out.result is None
    np.testing.assert_allclose(out.tau, ctrl.arm.gravity_torques(q) - 3.0 * qd, atol=1e-12)
    # away from the obstacle the stack is evaluated as usual
    far = Controller.from_params({**arm_params, "task_stack": ["posture"]})
    assert far.update(0.0, q, qd, None).fallback is None


def test_torque_limits_cut_the_lowest_levels_first_and_are_never_exceeded(rng):
    """With torque_limits the command stays within them; the lowest level gives way
    first (a higher one is scaled only once everything below is dropped); an out-of-reach
    target at the singular stretched pose still gives finite torques within the limits."""
    from arm_control.limits import limit_torque

    for _ in range(200):
        K, n = int(rng.integers(1, 4)), 3
        b = rng.normal(scale=2.0, size=n)
        levels = rng.normal(scale=20.0, size=(K, n))
        limits = rng.uniform(3.0, 30.0, size=n)
        out = limit_torque(b, levels, limits)
        assert np.all(np.abs(out.tau) <= limits + 1e-9)
        if not out.clipped:
            np.testing.assert_allclose(out.tau, b + out.scales @ levels, atol=1e-9)
        # a level is scaled only when every level below it is dropped
        for k in range(K):
            if out.scales[k] < 1.0:
                assert np.all(out.scales[k + 1 :] == 0.0)
        if np.all(np.abs(b + levels.sum(axis=0)) <= limits):
            assert np.all(out.scales == 1.0)
    arm_params = {
        "arm.link_lengths": [1.0, 1.0, 1.0],
        "arm.link_masses": [1.0, 1.0, 1.0],
        "arm.com_fractions": [0.5, 0.5, 0.5],
        "arm.link_inertias": [1.0 / 12.0] * 3,
    }
    ctrl = Controller.from_params(
        {
            **arm_params,
            "task_stack": ["operational", "posture"],
            "tasks.operational.coordinates": ["x", "y"],
            "torque_limits": [150.0, 80.0, 40.0],
        }
    )
    from arm_msgs_py.reference import Reference

    far = Reference.at_rest(("x", "y"), [5.0, 0.5])  # out of reach (the arm is 3 m)
    for q in (np.zeros(3), np.array([0.1, 0.0, 0.0]), np.radians([-40.0, 60.0, 30.0])):
        out = ctrl.update(0.0, q, np.zeros(3), far)
        assert np.all(np.isfinite(out.tau))
        assert np.all(np.abs(out.tau) <= np.array([150.0, 80.0, 40.0]) + 1e-9)
    with pytest.raises(ParamError, match="torque_limits"):
        Controller.from_params({**arm_params, "torque_limits": [1.0, -2.0, 3.0]})
