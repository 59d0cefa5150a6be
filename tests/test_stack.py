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


def _barrier_walk(samples, qd):
    """Walk the end effector up towards a wall at y = 1.9 (beta 0.1, margin 0.02) with a
    goal beyond it: (torques, rows in the hierarchy, each state's barrier check)."""
    arm = seed_arm()
    world = Obstacles(np.array([[0.5, 1.9, 3.0, 1.9]]), 0.1)
    tasks = [
        ObstacleAvoidanceTask(200, 30, world, 3, 0.02),
        OperationalTask(100, 20, ["x", "y"]),
        JointPostureTask(3, 10, 6),
    ]
    stack = TaskStack(tasks)
    goal = Reference.at_rest(("x", "y"), [1.6, 2.0])  # beyond the wall
    q = np.array([-0.2, 1.0, 0.3])
    J_dir = np.linalg.pinv(arm.jacobian(q)[1:]) @ np.array([0.0, 1.0])  # the end effector up
    taus, active, checks = [], [], []
    for s in np.linspace(0.0, 0.36, samples):
        state = ControlState.compute(arm, 0.0, q + s * J_dir, qd)
        refs = {
            "obstacle": tasks[0].fixed_reference,
            "operational": goal,
            "posture": tasks[2].hold_reference(state),
        }
        res = stack.compute(state, refs)
        taus.append(res.tau)
        level = res.levels[0]
        terms = tasks[0].evaluate(state, refs["obstacle"])
        ddot = terms.J @ accelerations(state, res.tau) + terms.Jdot_qd  # the rows' d-ddot
        active.append(level.activation.copy())
        checks.append((ddot, level.acceleration.copy(), level.activation.copy()))
    return np.array(taus), np.array(active), checks


def test_barrier_rows_hold_their_bound_engage_only_when_needed_and_without_a_torque_jump():
    """Walk towards a wall with a goal behind it.  Every barrier row's d-ddot is at least
    its bound; a row in the hierarchy gets exactly its bound; a row left out is the
    stack without it (the walk starts with none in); and the torque is continuous as
    rows engage (its largest change halves when the step halves)."""
    qd = np.array([0.3, -0.2, 0.4])
    taus, active, checks = _barrier_walk(1201, qd)
    assert active[0].sum() == 0 and active.sum(axis=1).max() >= 1  # rows come in on the way
    for ddot, bound, h in checks:
        assert np.all(ddot >= bound - 1e-7 * (1.0 + np.abs(bound)))
        np.testing.assert_allclose(ddot[h == 1.0], bound[h == 1.0], atol=1e-7)
    coarse = np.abs(np.diff(taus, axis=0)).max()
    fine = np.abs(np.diff(_barrier_walk(2401, qd)[0], axis=0)).max()
    assert coarse < 2.0, f"largest torque change between neighbouring poses {coarse:.3f} N m"
    assert fine < 0.6 * coarse, (fine, coarse)


def test_barrier_rows_leave_the_stack_alone_when_the_arm_moves_away():
    """Moving away from the wall (d-dot > 0) inside the barrier: no row is needed, and the
    torque is exactly that of the stack without the obstacle task."""
    arm = seed_arm()
    world = Obstacles(np.array([[0.0, 1.5, 3.0, 1.5]]), 0.1)
    q = np.radians([10.0, 50.0, 40.0])
    p = arm.forward_kinematics(q)[1:]
    world = Obstacles(np.array([[0.0, p[1] + 0.11, 3.0, p[1] + 0.11]]), 0.1)
    J = arm.jacobian(q)[1:]
    qd = np.linalg.pinv(J) @ np.array([0.0, -0.5])  # away from the wall, inside d_b
    goal = Reference.at_rest(("x", "y"), p + np.array([0.2, -0.1]))
    with_obstacle = TaskStack(
        [ObstacleAvoidanceTask(200, 30, world, 3, 0.02), OperationalTask(100, 20, ["x", "y"])]
    )
    without = TaskStack([OperationalTask(100, 20, ["x", "y"])])
    state = ControlState.compute(arm, 0.0, q, qd)
    res = with_obstacle.compute(
        state, {"obstacle": with_obstacle.tasks[0].fixed_reference, "operational": goal}
    )
    assert res.levels[0].activation.sum() == 0.0
    np.testing.assert_allclose(res.tau, without.compute(state, {"operational": goal}).tau)


def test_many_barrier_rows_at_once_scale_and_hold():
    """A round obstacle of 100 segments right by the end effector: 400 barrier rows (the
    end effector and three links against each), many near their bound at once.  The
    stack evaluates (no fallback), every row holds its bound, and the active set is
    small (at most the arm's three degrees of freedom are ever needed)."""
    q = np.radians([-40.0, 60.0, 30.0])
    qd = np.array([0.3, 0.5, 0.4])
    arm_params = {
        "arm.link_lengths": [1.0, 1.0, 1.0],
        "arm.link_masses": [1.0, 1.0, 1.0],
        "arm.com_fractions": [0.5, 0.5, 0.5],
        "arm.link_inertias": [1.0 / 12.0] * 3,
    }
    params = {
        **arm_params,
        "task_stack": ["obstacle", "operational", "posture"],
        "tasks.operational.coordinates": ["x", "y"],
        "tasks.obstacle.kp": 200.0,
        "tasks.obstacle.kd": 30.0,
    }
    ee = Controller.from_params(arm_params).arm.forward_kinematics(q)[1:]
    segs = _round_obstacle(ee + np.array([0.0, 0.45]), 0.3, 100)  # 0.15 m from the circle
    ctrl = Controller.from_params(
        {**params, "obstacles.segments": segs, "obstacles.safety_distance": 0.05}
    )
    goal = Reference.at_rest(("x", "y"), ee + np.array([0.0, 0.8]))  # through the obstacle
    out = ctrl.update(0.0, q, qd, goal)
    assert out.fallback is None
    task = ctrl.stack.tasks[0]
    assert task.dim == 400
    terms = task.evaluate(out.state, task.fixed_reference)
    ddot = terms.J @ accelerations(out.state, out.tau) + terms.Jdot_qd
    bound = terms.acceleration
    assert np.sum(bound > 0.0) > 10  # many rows ask for an outward acceleration
    assert np.all(ddot >= bound - 1e-7 * (1.0 + np.abs(bound)))
    assert 1 <= out.result.levels[0].activation.sum() <= 3


def test_a_lower_level_cannot_move_a_damped_level_near_a_singularity():
    """The arm nearly stretched with an x, y level asked to reach beyond: the level is
    damped (rank 1 of 2).  The posture level below changes its acceleration by no more
    than the bound the stack documents, sqrt(2 eps0) |A^-1/2 tau_posture|, and the x, y
    level still gets exactly its acceleration along the direction it keeps."""
    from arm_control.kernels import NULL_FRACTION

    arm = seed_arm()
    eps = 1e-3
    xy = OperationalTask(100, 20, ["x", "y"])
    both = TaskStack([xy, JointPostureTask(3, 25, 10)], eps)
    alone = TaskStack([xy], eps)
    goal = Reference.at_rest(("x", "y"), [3.5, 1.2])
    damped = 0
    for bend in (1e-1, 1e-2, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6, 0.0):
        for qd in (np.zeros(3), np.array([0.5, -1.0, 2.0])):
            q = np.array([0.3, bend, -0.7 * bend])
            state = ControlState.compute(arm, 0.0, q, qd)
            rest = {"posture": both.tasks[1].hold_reference(state)}
            res = both.compute(state, {"operational": goal, **rest})
            ref = alone.compute(state, {"operational": goal})
            J = state.terms.J[1:]
            change = J @ (accelerations(state, res.tau) - accelerations(state, ref.tau))
            w, V = np.linalg.eigh(state.A_inv)
            tau_low = res.levels[1].torque
            bound = np.sqrt(2 * NULL_FRACTION * eps) * np.linalg.norm(
                (V * np.sqrt(w)) @ V.T @ tau_low
            )
            assert np.abs(change).max() <= bound + 1e-9, (bend, change, bound)
            damped += res.levels[0].rank < 2
    assert damped >= 8  # the case is really damped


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


def test_a_stack_that_cannot_be_evaluated_falls_back_to_the_safe_torque_never_raises(
    monkeypatch,
):
    """A task whose rows come out non-finite (a registered Python task with a bug, say)
    makes the stack's torque non-finite: update() does not raise (nothing reaches a
    callback); it commands the documented fallback g(q) - D qd and says why."""
    from arm_control.tasks import TASKS

    class Broken(JointTask):
        name = "broken"
        summary = "a task that divides by zero"

        @classmethod
        def from_params(cls, p, arm, world):
            return cls(arm.n, cls.param(p, "kp"), cls.param(p, "kd"))

        def fill(self, state, ref, out):
            super().fill(state, ref, out)
            out[0, state.n + 1] = np.nan  # its Xdd_ref

    monkeypatch.setitem(TASKS, "broken", Broken)
    q = np.radians([-40.0, 60.0, 30.0])
    qd = np.array([0.3, -0.2, 0.1])
    ctrl = Controller.from_params(
        {"task_stack": ["orientation", "broken"], "fallback_damping": 3.0}, strict=False
    )
    out = ctrl.update(0.0, q, qd, None)
    assert out.fallback is not None and "non-finite" in out.fallback
    assert out.result is None
    np.testing.assert_allclose(out.tau, ctrl.arm.gravity_torques(q) - 3.0 * qd, atol=1e-12)
    # the same stack without the broken task is evaluated as usual
    ctrl.reconfigure({"task_stack": ["orientation"]})
    assert ctrl.update(0.001, q, qd, None).fallback is None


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
        # the scale kept is the largest that fits: a little more of the level that gave
        # way would break a limit (dropping every level would fail here)
        cut = [k for k in range(K) if out.scales[k] < 1.0]
        if cut and not out.clipped:
            k = cut[0]
            more = out.scales.copy()
            more[k] = min(1.0, more[k] + 1e-6)
            assert np.any(np.abs(b + more @ levels) > limits), (out.scales, k)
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
