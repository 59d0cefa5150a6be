"""Cubic and quintic trajectories: boundary conditions, derivatives, holds, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm_control.trajectories import Trajectory, cubic_coefficients, quintic_coefficients


def poly(c, t, d=0):
    p = np.polynomial.polynomial.Polynomial(c[::-1])
    return p.deriv(d)(t) if d else p(t)


def test_cubic_meets_the_four_boundary_conditions_in_absolute_time():
    """The assignment's 4x4 system with the corrected right-hand side [q0, qd0, qf, qdf]."""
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


# ------------------------------------------------------------------ orientation
def _so3_exp(r):
    """Rodrigues' formula, written out here (not arm_control.so3)."""
    r = np.asarray(r, dtype=float)
    a = np.linalg.norm(r)
    if a < 1e-12:
        return np.eye(3)
    k = r / a
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(a) * K + (1.0 - math.cos(a)) * K @ K


def _angle_between(Ra, Rb):
    """The angle of Ra^T Rb, as atan2 of its sine and cosine (acos alone loses half the
    digits near 0 and pi)."""
    M = Ra.T @ Rb
    sin = 0.5 * np.linalg.norm([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    return math.atan2(sin, 0.5 * (np.trace(M) - 1.0))


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_an_orientation_turns_on_the_geodesic_with_its_angular_velocity(kind):
    """rx, ry, rz through three waypoints (one near pi, where rotation vectors wrap):
    every sample is on the great circle between its waypoints, its velocity is the
    angular velocity of the samples (finite differences of the rotations), its
    acceleration that velocity's rate, and it rests at each waypoint."""
    r = np.array([[0.1, -0.2, 0.3], [0.0, 3.0, 0.4], [-1.0, 0.5, 0.2]])
    traj = Trajectory(
        ["x", "rx", "ry", "rz"], [0.0, 1.0, 2.5], np.column_stack([[0, 1, 2], r]), kind=kind
    )
    R = [_so3_exp(v) for v in r]
    h = 1e-5
    for t in np.linspace(0.0, 2.5, 41):
        s = traj.sample(t)
        Rt = _so3_exp(s.position[1:])
        i = 0 if t < 1.0 else 1
        a, b = R[i], R[i + 1]
        total = _angle_between(a, b)
        # on the geodesic: the angles to both ends add up to the segment's
        assert _angle_between(a, Rt) + _angle_between(Rt, b) == pytest.approx(total, abs=1e-9)
        if 0.0 < t < 2.5 and abs(t - 1.0) > 2 * h:
            Rp, Rm = (_so3_exp(traj.sample(t + d).position[1:]) for d in (h, -h))
            W = (Rp - Rm) / (2 * h) @ Rt.T  # skew(omega), world axes
            omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
            np.testing.assert_allclose(s.velocity[1:], omega, atol=1e-6)
            wp, wm = (traj.sample(t + d).velocity[1:] for d in (h, -h))
            np.testing.assert_allclose(s.acceleration[1:], (wp - wm) / (2 * h), atol=1e-4)
    for t, Ri in zip([0.0, 1.0, 2.5], R):
        s = traj.sample(t)
        assert _angle_between(_so3_exp(s.position[1:]), Ri) < 1e-9
        np.testing.assert_allclose(s.velocity[1:], 0.0, atol=1e-12)
    assert traj.sample(9.0).position[0] == 2.0  # the other coordinates as ever


def test_an_orientation_is_all_three_rotation_coordinates_at_rest_at_its_waypoints():
    with pytest.raises(ValueError, match="rx, ry and rz together"):
        Trajectory(["rx", "rz"], [0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="at rest"):
        Trajectory(["rx", "ry", "rz"], [0.0, 1.0], [[0.0] * 3, [1.0] * 3], [[0.0] * 3, [0.1, 0, 0]])


def test_a_3d_goal_replans_the_hands_origin_and_holds_its_orientation():
    """plan_to_point: x, y, z from the current reference to the goal at rest, rx, ry, rz
    held where they are at the switch (at rest); beyond the reach sphere, within the
    safety distance of a solid or below the table: GoalError with the reason."""
    from arm_control.goals import GoalError, plan_to_point
    from arm_sim.world import Obstacles

    coords = ["x", "y", "z", "rx", "ry", "rz"]
    old = Trajectory(
        coords, [0.0, 2.0], [[0.4, 0.0, 0.4, 3.0, 0.0, 0.0], [0.5, 0.2, 0.3, 2.8, 0.1, 0.0]]
    )
    world = Obstacles.from_params(
        {
            "obstacles.spheres": [0.3, -0.3, 0.3, 0.05],
            "obstacles.floor": True,
            "obstacles.safety_distance": 0.04,
        }
    )
    sphere = (np.array([0.0, 0.0, 0.333]), 0.9)
    t = 0.8
    new = plan_to_point(old, t, (0.35, 0.25, 0.2), 0.3, sphere, world)
    a, b = old.sample(t + 1e-7), new.sample(t + 1e-7)
    np.testing.assert_allclose(b.position, a.position, atol=1e-6)
    np.testing.assert_allclose(b.velocity[:3], a.velocity[:3], atol=1e-5)
    end = new.sample(new.tf)
    np.testing.assert_allclose(end.position[:3], [0.35, 0.25, 0.2], atol=1e-12)
    np.testing.assert_allclose(end.position[3:], old.sample(t).position[3:], atol=1e-9)
    np.testing.assert_allclose(end.velocity, 0.0, atol=1e-12)
    for goal, match in (
        ((1.5, 0.0, 0.3), "out of reach"),
        ((0.3, -0.3, 0.37), "sphere1"),  # 0.02 above the sphere's top
        ((0.4, 0.0, 0.02), "floor"),
        ((0.4, float("inf"), 0.2), "finite"),
    ):
        with pytest.raises(GoalError, match=match):
            plan_to_point(old, t, goal, 0.3, sphere, world)
    planar = Trajectory(["x", "y"], [0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(GoalError, match="needs x, y and z"):
        plan_to_point(planar, 0.5, (0.3, 0.0, 0.3), 0.3, sphere, world)
