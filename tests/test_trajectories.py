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
