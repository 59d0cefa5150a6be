"""Message <-> numpy conversion with validation, without a running graph.

The malformed messages are generated systematically (every field x every kind
of damage) and each must raise MessageError naming the topic and the field.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from arm_msgs_py.convert import (
    MessageError,
    command_msg,
    joint_state_msg,
    markers_msg,
    parse_command,
    parse_joint_state,
    parse_setpoint,
    pose_msg,
    seconds_to_time,
    setpoint_msg,
    time_to_seconds,
)
from arm_msgs_py.names import coordinate_names, joint_names

JOINTS = joint_names(3)
COORDS = coordinate_names(3)
BAD_VALUES = [math.nan, math.inf, -math.inf, 1e300]


def test_joint_state_round_trip_and_reordering():
    msg = joint_state_msg(1.25, JOINTS, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    t, q, qd, eff = parse_joint_state(msg, JOINTS)
    assert t == 1.25
    np.testing.assert_array_equal(q, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(eff, [4.0, 5.0, 6.0])
    msg.name = ["joint3", "joint1", "joint2"]  # any order, mapped by name
    _, q, qd, _ = parse_joint_state(msg, JOINTS)
    np.testing.assert_array_equal(q, [0.2, 0.3, 0.1])
    msg.effort = []
    assert parse_joint_state(msg, JOINTS)[3] is None


def _joint_state_cases():
    good = {
        "name": list(JOINTS),
        "position": [0.1, 0.2, 0.3],
        "velocity": [0.0, 0.1, 0.2],
        "effort": [1.0, 2.0, 3.0],
    }
    cases = []
    for field in ("position", "velocity", "effort"):
        for i, v in itertools.product(range(3), BAD_VALUES):
            vals = list(good[field])
            vals[i] = v
            cases.append(({field: vals}, field))
        for length in (1, 2, 4):
            cases.append(({field: [0.0] * length}, field))
    for field in ("position", "velocity"):
        cases.append(({field: []}, field))
    names_cases = [
        ["joint1", "joint2"],
        ["joint1", "joint2", "joint3", "joint4"],
        ["joint1", "joint2", "jointX"],
        ["joint1", "joint1", "joint2"],
        [],
    ]
    cases += [({"name": n}, "names" if len(n) != 3 else "name") for n in names_cases]
    return good, cases


def test_every_malformed_joint_state_is_rejected_with_its_field():
    good, cases = _joint_state_cases()
    for change, field in cases:
        fields = {**good, **change}
        msg = joint_state_msg(
            0.0, fields["name"], fields["position"], fields["velocity"], fields["effort"]
        )
        with pytest.raises(MessageError) as err:
            parse_joint_state(msg, JOINTS)
        text = str(err.value)
        assert "/joint_states" in text
        assert field.rstrip("s") in text or "name" in text, (change, text)
    assert len(cases) >= 50  # cases tried


def test_command_round_trip_and_rejections():
    stamp, tau = parse_command(command_msg(0.5, JOINTS, [1.0, -2.0, 3.0]), JOINTS)
    assert stamp == 500_000_000
    np.testing.assert_array_equal(tau, [1.0, -2.0, 3.0])
    tried = 0
    for i, v in itertools.product(range(3), BAD_VALUES):
        e = [1.0, 2.0, 3.0]
        e[i] = v
        with pytest.raises(MessageError, match="effort"):
            parse_command(command_msg(0.0, JOINTS, e), JOINTS)
        tried += 1
    for e in ([], [1.0], [1.0, 2.0, 3.0, 4.0]):
        with pytest.raises(MessageError, match="effort"):
            parse_command(command_msg(0.0, JOINTS, e), JOINTS)
        tried += 1
    with pytest.raises(MessageError, match="unknown"):
        parse_command(command_msg(0.0, ["a", "b", "c"], [1, 2, 3]), JOINTS)
    assert tried == 15


def test_setpoint_round_trip_and_rejections():
    sp = {"x": (1.0, 0.1, 0.01), "y": (2.0, 0.2, 0.02)}
    stamp, back = parse_setpoint(setpoint_msg(2.0, sp), COORDS)
    assert stamp == 2_000_000_000 and back == sp
    msg = setpoint_msg(0.0, sp)
    msg.points[0].velocities = []
    msg.points[0].accelerations = []
    assert parse_setpoint(msg, COORDS)[1]["x"] == (1.0, 0.0, 0.0)  # empty: zero

    def make(names, positions, velocities=None, points=1):
        m = JointTrajectory()
        m.joint_names = names
        m.points = [
            JointTrajectoryPoint(positions=positions, velocities=velocities or [])
            for _ in range(points)
        ]
        return m

    cases = [
        (make([], []), "empty"),
        (make(["x", "z"], [1.0, 2.0]), "unknown"),
        (make(["x", "x"], [1.0, 2.0]), "duplicate"),
        (make(["x"], [1.0], points=0), "one point"),
        (make(["x"], [1.0], points=2), "one point"),
        (make(["x", "y"], [1.0]), "positions"),
        (make(["x", "y"], [1.0, 2.0], [0.0]), "velocities"),
    ] + [(make(["theta", "x"], [0.0, v]), "positions") for v in BAD_VALUES]
    cases += [(make(["theta", "x"], [0.0, 0.0], [v, 0.0]), "velocities") for v in BAD_VALUES]
    for msg, reason in cases:
        with pytest.raises(MessageError, match=reason):
            parse_setpoint(msg, COORDS)


def test_time_is_exact_integer_nanoseconds():
    for t in (0.0, 0.001, 1.999, 123.456789):
        stamp = seconds_to_time(t)
        assert stamp.nanosec < 1_000_000_000
        assert time_to_seconds(stamp) == pytest.approx(t, abs=1e-12)
    assert seconds_to_time(0.003).nanosec == 3_000_000


def test_pose_and_markers():
    pose = pose_msg(1.0, math.pi / 2, 1.0, 2.0)
    assert pose.header.frame_id == "world"
    assert pose.pose.orientation.z == pytest.approx(math.sqrt(0.5))
    joints = np.array([[0, 0], [1, 0], [1, 1], [2, 1]], dtype=float)
    arr = markers_msg(0.0, joints, [(0, 0), (1, 1)], np.array([[0.0, 1.0, 2.0, 1.0]]), 0.1)
    by_ns = {m.ns: m for m in arr.markers}
    assert set(by_ns) == {"links", "joints", "end_effector", "path", "obstacles", "safety_band"}
    assert len(by_ns["links"].points) == 4
    assert all(m.header.frame_id == "world" for m in arr.markers)
    band = np.array([[p.x, p.y] for p in by_ns["safety_band"].points])
    # every point of the drawn band is at the safety distance from the segment
    from arm_control.tasks.obstacle import closest_point

    seg = np.array([0.0, 1.0, 2.0, 1.0])
    d = [np.linalg.norm(p - closest_point(p, seg)[0]) for p in band]
    np.testing.assert_allclose(d, 0.1, atol=1e-9)
