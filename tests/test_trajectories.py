"""Cubic and quintic trajectories: boundary conditions, derivatives, holds, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from arm_control.trajectories import Trajectory, cubic_coefficients, quintic_coefficients


def poly(c, t, d=0):
    p = np.polynomial.polynomial.Polynomial(c[::-1])
    return p.deriv(d)(t) if d else p(t)


def test_cubic_meets_the_four_boundary_conditions_in_absolute_time():
    """The seed's 4x4 system with the corrected right-hand side [q0, qd0, qf, qdf]."""
    t0, tf, q0, qd0, qf, qdf = 1.5, 4.0, 0.3, -0.2, 1.2, 0.5
    c = cubic_coefficients(t0, tf, q0, qd0, qf, qdf)
    assert poly(c, t0) == pytest.approx(q0)
    assert poly(c, t0, 1) == pytest.approx(qd0)
    assert poly(c, tf) == pytest.approx(qf)
    assert poly(c, tf, 1) == pytest.approx(qdf)


def test_quintic_meets_six_boundary_conditions():
    c = quintic_coefficients(0.5, 2.0, 1.0, 0.1, -1.0, 0.0, 0.3, -0.2)
    assert [poly(c, 0.5), poly(c, 0.5, 1), poly(c, 0.5, 2)] == pytest.approx([1.0, 0.1, 0.3])
    assert [poly(c, 2.0), poly(c, 2.0, 1), poly(c, 2.0, 2)] == pytest.approx([-1.0, 0.0, -0.2])


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_multi_segment_velocity_and_acceleration_are_the_derivatives(kind, rng):
    times = [0.0, 1.0, 2.5, 3.0]
    W = rng.normal(size=(4, 3))
    traj = Trajectory(["x", "y", "theta"], times, W, kind=kind)
    for t in rng.uniform(0.01, 2.99, 30):
        h = 1e-6
        s, sp, sm = traj.sample(t), traj.sample(t + h), traj.sample(t - h)
        np.testing.assert_allclose(s.velocity, (sp.position - sm.position) / (2 * h), atol=1e-5)
        np.testing.assert_allclose(s.acceleration, (sp.velocity - sm.velocity) / (2 * h), atol=1e-4)
    for i, t in enumerate(times):
        np.testing.assert_allclose(traj.sample(t).position, W[i], atol=1e-12)
    # position and velocity continuous at the inner waypoints
    for t in times[1:-1]:
        a, b = traj.sample(t - 1e-9), traj.sample(t + 1e-9)
        np.testing.assert_allclose(a.position, b.position, atol=1e-7)
        np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-6)


def test_quintic_starts_and_ends_with_zero_acceleration():
    traj = Trajectory(["joint1"], [0.0, 2.0], [[0.0], [1.0]], kind="quintic")
    assert traj.sample(1e-9).acceleration[0] == pytest.approx(0.0, abs=1e-6)
    assert traj.sample(2.0 - 1e-9).acceleration[0] == pytest.approx(0.0, abs=1e-6)
    cubic = Trajectory(["joint1"], [0.0, 2.0], [[0.0], [1.0]])
    assert cubic.sample(1e-9).acceleration[0] == pytest.approx(1.5)  # 6 (qf - q0) / T^2


def test_holds_before_and_after():
    traj = Trajectory(["x"], [1.0, 2.0], [[0.5], [1.5]])
    for t, p in ((0.0, 0.5), (1.0, 0.5), (2.0, 1.5), (9.0, 1.5)):
        s = traj.sample(t)
        assert s.position[0] == pytest.approx(p)
        assert s.velocity[0] == 0.0
        assert s.acceleration[0] == 0.0


def test_with_start_replaces_the_first_waypoint():
    traj = Trajectory(["x", "y"], [0.0, 1.0, 2.0], [[0, 0], [1, 1], [2, 0]]).with_start([0.5, -0.5])
    np.testing.assert_allclose(traj.sample(0.0).position, [0.5, -0.5])
    np.testing.assert_allclose(traj.sample(2.0).position, [2, 0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"times": [0.0, 0.0]}, "times"),
        ({"times": [1.0, 0.5]}, "times"),
        ({"times": [0.0, float("nan")]}, "times"),
        ({"waypoints": [[0.0], [float("inf")]]}, "waypoints"),
        ({"waypoints": [[0.0, 1.0], [1.0, 2.0]]}, "waypoints"),
        ({"coordinates": []}, "coordinates"),
        ({"coordinates": ["x", "x"], "waypoints": [[0, 0], [1, 1]]}, "coordinates"),
        ({"kind": "septic"}, "kind"),
        ({"velocities": [[0.0]]}, "velocities"),
    ],
)
def test_invalid_input_raises_a_clear_error(kwargs, match):
    args = {"coordinates": ["x"], "times": [0.0, 1.0], "waypoints": [[0.0], [1.0]]}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Trajectory(**args)


def test_cubic_rejects_tf_not_after_t0():
    with pytest.raises(ValueError, match="tf"):
        cubic_coefficients(1.0, 1.0, 0, 0, 1, 0)


def test_a_goal_replans_x_y_from_the_current_reference_and_bad_goals_are_refused():
    """plan_to_goal: continuous position and velocity at the switch, at rest on the goal,
    peak speed = goal_speed; out of reach, inside a safety band, or a trajectory
    without x, y: GoalError with the reason."""
    from arm_control.goals import GoalError, plan_to_goal
    from arm_sim.world import Obstacles

    old = Trajectory(["theta", "x", "y"], [0.0, 2.0], [[0.0, 2.0, 0.5], [0.3, 1.0, 2.0]])
    none = Obstacles(np.zeros((0, 4)))
    t = 0.7
    new = plan_to_goal(old, t, (1.5, 1.8), 0.5, [1.0, 1.0, 1.0], none)
    after = t + 1e-7  # the new cubic leaves the old trajectory at t with its velocity
    a, b = old.sample(after), new.sample(after)
    np.testing.assert_allclose(b.position, a.position, atol=1e-9)
    np.testing.assert_allclose(b.velocity, a.velocity, atol=1e-5)
    end = new.sample(new.tf)
    np.testing.assert_allclose(end.position[1:], [1.5, 1.8], atol=1e-12)
    np.testing.assert_allclose(end.velocity, 0.0, atol=1e-12)
    assert end.position[0] == pytest.approx(a.position[0])  # theta comes to rest where it is
    rest = Trajectory(["x", "y"], [0.0, 1.0], [[2.0, 0.5], [2.0, 0.5]])
    straight = plan_to_goal(rest, 1.0, (1.0, 0.5), 0.4, [1.0, 1.0, 1.0], none)
    speeds = [abs(straight.sample(s).velocity[0]) for s in np.linspace(1.0, straight.tf, 401)]
    assert max(speeds) == pytest.approx(0.4, rel=1e-3)
    wall = Obstacles(np.array([[0.0, 1.0, 2.0, 1.0]]), 0.1)
    for goal, match in (
        ((5.0, 0.0), "out of reach"),
        ((0.0, 0.0), "out of reach"),  # inside the inner radius of a (2, 0.5, 0.5) arm
        ((1.0, 1.05), "safety band"),
        ((float("nan"), 1.0), "finite"),
    ):
        if goal == (0.0, 0.0):
            with pytest.raises(GoalError, match=match):
                plan_to_goal(old, t, goal, 0.5, [2.0, 0.5, 0.5], wall)
            continue
        with pytest.raises(GoalError, match=match):
            plan_to_goal(old, t, goal, 0.5, [1.0, 1.0, 1.0], wall)
    joints = Trajectory(["joint1"], [0.0, 1.0], [[0.0], [1.0]])
    with pytest.raises(GoalError, match="needs x and y"):
        plan_to_goal(joints, 0.5, (1.0, 1.0), 0.5, [1.0, 1.0, 1.0], none)
