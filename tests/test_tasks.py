"""Each task's Jacobian and J-dot qd against finite differences of its own coordinates."""

from __future__ import annotations

import numpy as np
import pytest

from arm_control.errors import ConfigError, InvalidGain
from arm_control.state import ControlState
from arm_control.tasks import (
    JointPostureTask,
    JointTask,
    ObstacleAvoidanceTask,
    OperationalTask,
    OrientationTask,
)
from arm_control.tasks.obstacle import closest_point

from conftest import random_arm

EPS = 1e-6


def check_task_derivatives(task, arm, q, qd):
    def state(x, v=qd):
        return ControlState.compute(arm, 0.0, x, v)

    s = state(q)
    J = task.jacobian(s)
    fd = np.stack(
        [
            (task.value(state(q + EPS * e)) - task.value(state(q - EPS * e))) / (2 * EPS)
            for e in np.eye(arm.n)
        ],
        axis=1,
    )
    np.testing.assert_allclose(J, fd, atol=1e-6)
    jdot = (
        (task.jacobian(state(q + EPS * qd)) - task.jacobian(state(q - EPS * qd))) @ qd / (2 * EPS)
    )
    np.testing.assert_allclose(task.jacobian_dot_qdot(s), jdot, atol=1e-5)
    terms = task.evaluate(s, task.hold_reference(s))
    np.testing.assert_allclose(terms.J, J)
    np.testing.assert_allclose(terms.Jdot_qd, task.jacobian_dot_qdot(s))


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
            task = ObstacleAvoidanceTask(1, 1, seg, 0.05 * reach, 0.1, infinite)
            check_task_derivatives(task, arm, q, qd)
        at_end = closest_point(p, seg)[1]
        checked["end" if at_end else "interior"] += 1
    assert checked["interior"] > 5 and checked["end"] > 5, checked


def test_obstacle_distance_normal_and_activation():
    seg = [0.0, 1.0, 2.0, 1.0]  # wall y = 1 from x = 0 to 2
    task = ObstacleAvoidanceTask(100.0, 10.0, seg, safety_distance=0.1, activation_margin=0.2)
    arm = random_arm(np.random.default_rng(1), 2)
    # find a pose whose end effector is below the wall, 0.25 m away: partly active
    for d, expected in ((0.35, 0.0), (0.3, 0.0), (0.25, 0.5), (0.2, 1.0), (0.15, 1.0)):
        dist, n, at_end = task.geometry(np.array([1.0, 1.0 - d]))[0]
        assert dist == pytest.approx(d)
        np.testing.assert_allclose(n, [0.0, -1.0])
        assert not at_end
        from arm_control.tasks.obstacle import smoothstep

        h = smoothstep((task.activation_distance - dist) / (0.5 * task.activation_margin))
        assert h == pytest.approx(expected)
    assert task.activation_distance == pytest.approx(0.3)
    del arm


def test_obstacle_pushes_out_along_the_normal_and_damps():
    """dd_ref = 2 kp (d* - d) - kd d-dot: positive (away) when inside d*, damping opposes approach."""
    from arm_sim.model import PlanarArm

    arm = PlanarArm([1.0], [1.0], [0.5], [0.1], gravity=0.0)
    # one link along +x, end effector at (1, 0); wall y = 0.2 above it
    task = ObstacleAvoidanceTask(
        50.0, 5.0, [0.0, 0.2, 2.0, 0.2], safety_distance=0.1, activation_margin=0.2
    )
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
        (lambda: ObstacleAvoidanceTask(1, 1, [0, 0, 1], 0.1, 0.1), "segments"),
        (lambda: ObstacleAvoidanceTask(1, 1, [0, 0, 0, 0], 0.1, 0.1), "equal end points"),
        (lambda: ObstacleAvoidanceTask(1, 1, [0, 0, 1, 1], -0.1, 0.1), "safety_distance"),
        (lambda: ObstacleAvoidanceTask(1, 1, [0, 0, 1, 1], 0.1, 0.0), "activation_margin"),
        (lambda: ObstacleAvoidanceTask(1, 1, [], 0.1, 0.1), "segment"),
    ],
)
def test_bad_task_configuration_is_rejected(factory, match):
    with pytest.raises(ConfigError, match=match):
        factory()
