"""A whole trajectory on /arm/joint_trajectory (arm_control.trajectory_input): read,
checked, and made the new plan through its points, continuous where it leaves the old."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from arm_control.goals import GoalError
from arm_control.schedule import SetpointSchedule
from arm_control.setpoints import SetpointGenerator, measured_start
from arm_control.trajectories import Trajectory
from arm_control.trajectory_input import parse_trajectory_input, plan_through_points
from arm_msgs_py.parse import MessageError
from arm_sim.model import PlanarArm

JOINTS = ("joint1", "joint2", "joint3")
OPERATIONAL = ("theta", "x", "y")
MS = 1_000_000


def msg(names, points, stamp_ns=0):
    """A JointTrajectory-shaped object: points as (time_from_start [s], positions[, velocities])."""

    def duration(t):
        ns = int(round(t * 1e9))
        return SimpleNamespace(sec=ns // 10**9, nanosec=ns % 10**9)

    return SimpleNamespace(
        header=SimpleNamespace(
            stamp=SimpleNamespace(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
        ),
        joint_names=list(names),
        points=[
            SimpleNamespace(
                time_from_start=duration(p[0]),
                positions=list(p[1]),
                velocities=list(p[2]) if len(p) > 2 else [],
                accelerations=[],
            )  # fmt: skip
            for p in points
        ],
    )


def running(coords=JOINTS, kind="cubic"):
    """A plan in motion at t = 0.5 s (the middle of a cubic)."""
    m = len(coords)
    return Trajectory(coords, [0.0, 1.0], [[0.0] * m, [0.6] * m], None, kind)


POINTS = [(0.5, [0.3, -0.2, 0.4]), (1.2, [0.8, 0.1, -0.3]), (2.0, [1.0, 0.5, 0.0])]


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_the_plan_passes_each_point_at_its_time_and_leaves_the_old_one_smoothly(kind):
    old = running(kind=kind)
    new = plan_through_points(
        old, 0.5, parse_trajectory_input(msg(JOINTS, POINTS)), JOINTS, OPERATIONAL
    )
    for tfs, pos in POINTS:
        np.testing.assert_allclose(new.sample(0.5 + tfs).position, pos, atol=1e-9)
    # it leaves where the old plan is, as fast as it goes there (a setpoint a microsecond on)
    here, there = old.sample(0.5), new.sample(0.5)
    np.testing.assert_allclose(there.position, here.position, atol=1e-12)
    np.testing.assert_allclose(new.velocities[0], here.velocity, atol=1e-12)
    step = new.sample(0.5 + 1e-6)
    np.testing.assert_allclose(step.velocity, here.velocity, atol=1e-4)
    end = new.sample(0.5 + 2.0 + 1.0)  # after the last point: held there, at rest
    np.testing.assert_allclose(end.position, POINTS[-1][1], atol=1e-12)
    np.testing.assert_allclose(end.velocity, 0.0, atol=1e-12)
    assert new.kind == kind


def test_given_velocities_are_passed_and_unnamed_coordinates_come_to_rest_in_place():
    old = running()
    pts = [(0.4, [0.3], [0.5]), (1.0, [0.9], [0.0])]
    new = plan_through_points(
        old, 0.5, parse_trajectory_input(msg(["joint2"], pts)), JOINTS, OPERATIONAL
    )
    np.testing.assert_allclose(new.sample(0.9).velocity[1], 0.5, atol=1e-12)
    np.testing.assert_allclose(new.sample(1.5).position[1], 0.9, atol=1e-12)
    start = old.sample(0.5).position
    np.testing.assert_allclose(new.sample(5.0).position[[0, 2]], start[[0, 2]], atol=1e-12)


def test_operational_coordinates_by_name_and_a_stamp_in_the_future():
    old = running(OPERATIONAL)
    inp = parse_trajectory_input(msg(["x", "y"], [(0.5, [1.5, 1.0])], stamp_ns=800 * MS))
    new = plan_through_points(old, 0.5, inp, JOINTS, OPERATIONAL)
    np.testing.assert_allclose(new.sample(1.3).position[1:], [1.5, 1.0], atol=1e-9)
    assert new.tf == pytest.approx(1.3)


def test_the_schedule_publishes_the_new_plan_from_its_next_period_to_1e9():
    """The trajectory node's schedule (offline): the setpoints before the re-plan stay as
    they were published, every one after is the new plan's sample at its stamp."""
    out = SimpleNamespace(setpoints=[], setpoint=None, log=lambda *a: None)
    out.setpoint = lambda stamp, ref: out.setpoints.append((stamp, ref))
    arm = PlanarArm([1.0] * 3, [1.0] * 3, [0.5] * 3, [1 / 12] * 3)
    sch = SetpointSchedule(
        SetpointGenerator(running(), True), out, lookahead=4,
        measure=lambda q: measured_start(arm, q), stop_time=0.0,
    )  # fmt: skip
    q0 = np.zeros(3)
    for k in range(300):
        sch.state(k * MS, q0)
    inp = parse_trajectory_input(msg(JOINTS, POINTS))
    t, new = sch.replan(lambda tr, t: plan_through_points(tr, t, inp, JOINTS, OPERATIONAL))
    before = len(out.setpoints)
    for k in range(300, 3000):
        sch.state(k * MS, q0)
    after = [(s, r) for s, r in out.setpoints[before:] if s > t * 1e9]
    assert len(after) > 2500
    for stamp, ref in after:
        np.testing.assert_allclose(ref.position, new.sample(stamp / 1e9).position, atol=1e-9)
    first = min(s for s, _ in after)
    assert first == int(round(t * 1e9)) + MS  # the next period


@pytest.mark.parametrize(
    ("names", "points", "why"),
    [
        (
            ["joint1", "jiont2"],
            [(1.0, [0, 0])],
            r"unknown name\(s\) \['jiont2'\]; did you mean 'joint2'",
        ),
        (["joint1", "x"], [(1.0, [0, 0])], "mixed kinds: joints \\['joint1'\\] and operational"),
        (["theta"], [(1.0, [0.0])], r"\['theta'\]: the trajectory node drives \['joint1'"),
    ],
)
def test_names_the_plan_cannot_take_are_refused_with_the_reason(names, points, why):
    with pytest.raises(GoalError, match=why):
        plan_through_points(
            running(), 0.5, parse_trajectory_input(msg(names, points)), JOINTS, OPERATIONAL
        )


@pytest.mark.parametrize(
    ("names", "points", "why"),
    [
        (
            JOINTS,
            [(0.5, [0, 0, 0]), (0.5, [1, 1, 1])],
            r"points\[1\] at 0.5 s is not after points\[0\]",
        ),
        (JOINTS, [(0.0, [0, 0, 0])], r"points\[0\].time_from_start is 0 s: it must be > 0"),
        (JOINTS, [(1.0, [0, float("nan"), 0])], r"points\[0\].positions\[1\] is nan"),
        (JOINTS, [(1.0, [0, 0])], r"points\[0\].positions has 2 values, expected 3"),
        (JOINTS, [(1.0, [0, 0, 0], [0, 0, 0]), (2.0, [0, 0, 0])], "at every point or at none"),
        (JOINTS, [(1.0, [0, 0, 0], [0, float("inf"), 0])], r"velocities\[1\] is inf"),
        ([], [(1.0, [])], "joint_names is empty"),
        (["joint1", "joint1"], [(1.0, [0, 0])], "duplicate names"),
        (JOINTS, [], "no points"),
    ],
)
def test_a_malformed_message_is_refused_with_the_field(names, points, why):
    with pytest.raises(MessageError, match=why):
        parse_trajectory_input(msg(names, points))


def test_a_stamp_before_the_next_period_is_refused():
    inp = parse_trajectory_input(msg(JOINTS, [(0.1, [0, 0, 0])], stamp_ns=200 * MS))
    with pytest.raises(GoalError, match="stamp 0 means from now"):
        plan_through_points(running(), 0.5, inp, JOINTS, OPERATIONAL)
