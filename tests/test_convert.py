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

from arm_msgs_py.cdr import header_stamp_ns
from arm_msgs_py.convert import (
    JointStateFiller,
    SetpointFiller,
    TaskErrorsFiller,
    command_msg,
    joint_state_msg,
    markers_msg,
    pose_msg,
    seconds_to_time,
    setpoint_msg,
    task_errors_msg,
)
from arm_msgs_py.names import coordinate_names, joint_names
from arm_msgs_py.parse import (
    MessageError,
    parse_command,
    parse_joint_state,
    parse_markers,
    parse_pose,
    parse_setpoint,
    parse_task_errors,
    rotation_vector,
    time_to_seconds,
)
from arm_msgs_py.reference import Reference
from arm_sim.world import Obstacles, closest_point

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
    """(field changes, the text the rejection must contain)."""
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
            cases.append(({field: vals}, f"{field}[{i}]"))
        for length in (1, 2, 4):
            cases.append(({field: [0.0] * length}, f"{field} has {length} values, expected 3"))
    for field in ("position", "velocity"):
        cases.append(({field: []}, f"{field} has 0 values"))
    cases += [
        ({"name": ["joint1", "joint2"]}, "2 names, expected 3"),
        ({"name": ["joint1", "joint2", "joint3", "joint4"]}, "4 names, expected 3"),
        ({"name": ["joint1", "joint2", "jointX"]}, "unknown name(s) ['jointX']"),
        ({"name": ["joint1", "joint1", "joint2"]}, "duplicate names"),
        ({"name": []}, "0 names, expected 3"),
    ]
    return good, cases


def test_every_malformed_joint_state_is_rejected_with_its_field():
    good, cases = _joint_state_cases()
    for change, expected in cases:
        fields = {**good, **change}
        msg = joint_state_msg(
            0.0, fields["name"], fields["position"], fields["velocity"], fields["effort"]
        )
        with pytest.raises(MessageError) as err:
            parse_joint_state(msg, JOINTS)
        text = str(err.value)
        assert text.startswith("/joint_states: "), text
        assert expected in text, (change, text)


def test_command_round_trip_and_rejections():
    stamp, tau = parse_command(command_msg(0.5, JOINTS, [1.0, -2.0, 3.0]), JOINTS)
    assert stamp == 500_000_000
    np.testing.assert_array_equal(tau, [1.0, -2.0, 3.0])
    for i, v in itertools.product(range(3), BAD_VALUES):
        e = [1.0, 2.0, 3.0]
        e[i] = v
        with pytest.raises(MessageError, match=rf"^/arm/joint_commands: effort\[{i}\]"):
            parse_command(command_msg(0.0, JOINTS, e), JOINTS)
    for e in ([], [1.0], [1.0, 2.0, 3.0, 4.0]):
        with pytest.raises(MessageError, match=f"effort has {len(e)} values, expected 3"):
            parse_command(command_msg(0.0, JOINTS, e), JOINTS)
    with pytest.raises(MessageError, match="unknown"):
        parse_command(command_msg(0.0, ["a", "b", "c"], [1, 2, 3]), JOINTS)


def test_setpoint_round_trip_and_rejections():
    sp = Reference(("x", "y"), np.array([1.0, 2.0]), np.array([0.1, 0.2]), np.array([0.01, 0.02]))
    stamp, back = parse_setpoint(setpoint_msg(2.0, sp), COORDS)
    assert stamp == 2_000_000_000 and back.coordinates == ("x", "y")
    for a, b in zip(back[1:], sp[1:]):
        np.testing.assert_array_equal(a, b)
    msg = setpoint_msg(0.0, sp)
    msg.points[0].velocities = []
    msg.points[0].accelerations = []
    x = parse_setpoint(msg, COORDS)[1].select(["x"])
    assert (x.position[0], x.velocity[0], x.acceleration[0]) == (1.0, 0.0, 0.0)  # empty: zero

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


def test_pose_round_trip():
    pose = pose_msg(1.0, math.pi / 2, 1.0, 2.0)
    assert pose.header.frame_id == "world"
    assert pose.pose.orientation.z == pytest.approx(math.sqrt(0.5))
    stamp, position, orientation = parse_pose(pose)
    assert stamp == 1_000_000_000 and position.tolist() == [1.0, 2.0, 0.0]
    np.testing.assert_allclose(rotation_vector(orientation), [0.0, 0.0, math.pi / 2], atol=1e-15)
    pose.pose.orientation.w = 0.5  # not a rotation
    with pytest.raises(MessageError, match="not a unit quaternion"):
        parse_pose(pose)
    pose.pose.position.x = math.nan
    with pytest.raises(MessageError, match="/arm/ee_pose: pose"):
        parse_pose(pose)


def test_a_quaternion_is_its_rotation_vector_either_sign_and_at_zero(rng):
    """(x, y, z, w) = (sin(a/2) k, cos(a/2)): the rotation vector a k, a in [0, pi]."""
    for _ in range(50):
        k = rng.normal(size=3)
        k /= np.linalg.norm(k)
        a = rng.uniform(0.0, math.pi)
        quat = np.array([*(math.sin(a / 2) * k), math.cos(a / 2)])
        np.testing.assert_allclose(rotation_vector(quat), a * k, atol=1e-12)
        np.testing.assert_allclose(rotation_vector(-quat), a * k, atol=1e-12)
    np.testing.assert_array_equal(rotation_vector([0.0, 0.0, 0.0, 1.0]), 0.0)


def test_task_errors_labels_round_trip():
    class Level:
        name = "operational"
        coordinates = ("x", "y")
        error = np.array([0.1, -0.2])
        activation = np.array([1.0, 0.5])
        acceleration = np.array([3.0, 4.0])

    te = parse_task_errors(task_errors_msg(0.5, [Level()]))
    assert te.stamp_ns == 500_000_000
    assert te.labels == (("operational", "x"), ("operational", "y"))
    np.testing.assert_array_equal(te.error, Level.error)
    np.testing.assert_array_equal(te.activation, Level.activation)
    msg = task_errors_msg(0.5, [Level()])
    msg.name[1] = "no-slash"
    with pytest.raises(MessageError, match="'no-slash' is not <task>/<coordinate>"):
        parse_task_errors(msg)


def test_markers_draw_the_world_given_to_them():
    joints = np.array([[0, 0], [1, 0], [1, 1], [2, 1]], dtype=float)
    world = Obstacles(np.array([[0.0, 1.0, 2.0, 1.0]]), 0.1)
    arr = markers_msg(0.0, joints, [(0, 0), (1, 1)], world.drawn_lines(), world.band_lines())
    assert all(m.header.frame_id == "world" for m in arr.markers)
    pts = parse_markers(arr)
    assert set(pts) == {"links", "joints", "end_effector", "path", "obstacles", "safety_band"}
    np.testing.assert_array_equal(pts["links"], joints)
    np.testing.assert_array_equal(pts["obstacles"], [[0.0, 1.0], [2.0, 1.0]])
    # every point of the drawn band is at the safety distance from the segment
    seg = world.segments[0]
    d = [np.linalg.norm(p - closest_point(p, seg)[0]) for p in pts["safety_band"]]
    np.testing.assert_allclose(d, 0.1, atol=1e-9)
    no_world = parse_markers(markers_msg(0.0, joints))
    assert "obstacles" not in no_world and "safety_band" not in no_world


def test_fillers_reuse_one_message_and_carry_each_ticks_values():
    """A filled message reads back, through the same parsers, as what was put in; the next
    fill changes the values (one message, filled in place, not a stale copy)."""
    states = JointStateFiller(JOINTS)
    for k in range(3):
        q = np.array([0.1, -0.2, 0.3]) * (k + 1)
        msg = states.fill(1_500_000_000 + k, q, 2 * q, 3 * q)
        t, q2, qd2, eff2 = parse_joint_state(msg, JOINTS)
        assert t == pytest.approx(1.5 + k * 1e-9)
        np.testing.assert_array_equal(q2, q)
        np.testing.assert_array_equal(qd2, 2 * q)
        np.testing.assert_array_equal(eff2, 3 * q)
    cmd = JointStateFiller(JOINTS, ("effort",)).fill(7, effort=[1.0, 2.0, 3.0])
    assert list(cmd.position) == [] and parse_command(cmd, JOINTS)[0] == 7
    sp = SetpointFiller(("x", "y"))
    ref = Reference(("x", "y"), np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0]))
    stamp, back = parse_setpoint(sp.fill(2_000_000_000, ref), COORDS)
    assert stamp == 2_000_000_000 and back.coordinates == ("x", "y")
    np.testing.assert_array_equal(back.acceleration, [5.0, 6.0])
    errors = TaskErrorsFiller([("operational", ("x", "y")), ("posture", JOINTS)])
    te = parse_task_errors(errors.fill(5, np.arange(5.0), np.ones(5), -np.arange(5.0)))
    assert te.stamp_ns == 5


def test_header_stamp_from_the_serialized_message_bytes():
    """The stamp read from CDR bytes equals the message's, for every stamped type the
    graph reads raw, in both byte orders; junk is a MessageError."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from arm_msgs_py.convert import clock_msg

    for msg in (
        joint_state_msg(12.345678901, JOINTS, [0.0] * 3, [0.0] * 3, [0.0] * 3),
        setpoint_msg(3.000000001, Reference.at_rest(("x",), [1.0])),
        pose_msg(0.25, 0.0, 1.0, 2.0),
    ):
        data = serialize_message(msg)
        stamp = msg.header.stamp
        assert header_stamp_ns(data) == stamp.sec * 1_000_000_000 + stamp.nanosec
    clock = clock_msg(99.5)
    assert isinstance(clock, Clock)
    assert header_stamp_ns(serialize_message(clock)) == 99_500_000_000
    big = bytes([0, 0, 0, 0]) + (7).to_bytes(4, "big") + (5).to_bytes(4, "big")
    assert header_stamp_ns(big) == 7_000_000_005
    for junk in (b"", b"\x00\x01\x00", b"\x07" * 16):
        with pytest.raises(MessageError):
            header_stamp_ns(junk)


def test_cdr_readers_decode_what_rclpy_serializes(rng):
    """arm_msgs_py.cdr against rclpy's own serialization: random joint states (any names,
    lengths, frame ids) and setpoints read back field for field; every truncation of the
    bytes is a MessageError (never another exception), unless it only drops padding."""
    from rclpy.serialization import serialize_message

    from arm_msgs_py.cdr import read_joint_state, read_joint_trajectory

    for k in range(40):
        n = int(rng.integers(0, 6))
        names = [f"j{i}_{'x' * int(rng.integers(0, 5))}" for i in range(n)]
        lens = rng.integers(0, 5, size=3)
        msg = joint_state_msg(
            float(rng.uniform(0, 1e4)), names, *(rng.normal(size=m).tolist() for m in lens)
        )
        msg.header.frame_id = "f" * int(rng.integers(0, 7))
        view = read_joint_state(serialize_message(msg))
        assert (view.header.stamp.sec, view.header.stamp.nanosec) == (
            msg.header.stamp.sec,
            msg.header.stamp.nanosec,
        )
        assert view.header.frame_id == msg.header.frame_id and view.name == list(msg.name)
        for field in ("position", "velocity", "effort"):
            np.testing.assert_array_equal(getattr(view, field), np.array(getattr(msg, field)))
        coords = tuple(COORDS[: 1 + k % len(COORDS)])
        ref = Reference(coords, *(rng.normal(size=len(coords)) for _ in range(3)))
        sp = setpoint_msg(float(rng.uniform(0, 100)), ref)
        tv = read_joint_trajectory(serialize_message(sp))
        assert tv.joint_names == list(coords) and len(tv.points) == 1
        np.testing.assert_array_equal(tv.points[0].velocities, ref.velocity)
        stamp, back = parse_setpoint(tv, COORDS)
        assert stamp == sp.header.stamp.sec * 1_000_000_000 + sp.header.stamp.nanosec
        np.testing.assert_array_equal(back.acceleration, ref.acceleration)
    # a cut that only drops the serializer's trailing padding decodes to the same message
    data = serialize_message(joint_state_msg(1.0, JOINTS, [1.0] * 3, [2.0] * 3, [3.0] * 3))
    full = read_joint_state(data)
    for cut in range(len(data)):
        try:
            part = read_joint_state(data[:cut])
        except MessageError as exc:
            assert "/joint_states" in str(exc)
            continue
        assert cut >= len(data) - 7 and part.name == full.name
        np.testing.assert_array_equal(part.effort, full.effort)
    data = serialize_message(setpoint_msg(1.0, Reference.at_rest(("x", "y"), [1.0, 2.0])))
    full = read_joint_trajectory(data)
    for cut in range(len(data)):
        try:
            part = read_joint_trajectory(data[:cut])
        except MessageError as exc:
            assert "/arm/setpoint" in str(exc)
            continue
        assert cut >= len(data) - 7 and part.joint_names == full.joint_names
        np.testing.assert_array_equal(part.points[0].positions, full.points[0].positions)


@pytest.mark.parametrize("path_points", [0, 1, 5, 300])
@pytest.mark.parametrize("contacts", [0, 1, 3])
def test_our_marker_array_cdr_is_rclpys(path_points, contacts):
    """The real-time simulator publishes its markers serialized by arm_msgs_py.cdr (Python,
    interruptible) instead of rclpy's conversion (C, with the interpreter lock held): the
    bytes must be rclpy's (but the padding, which rclpy leaves uninitialised) and decode to
    the same message, for any path length, contacts coming and going, text, colors and
    odd-length strings (the alignment after them)."""
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray

    from arm_msgs_py.cdr import marker_array_bytes
    from arm_msgs_py.convert import MarkersFiller

    walls = np.array([[[1.45, 1.25], [2.8, 1.25]], [[0.0, 2.5], [0.5, 2.5]]])
    band = walls + 0.05
    f = MarkersFiller(walls, band, 200)
    for i in range(path_points):
        f.add_path_point(0.01 * i, 0.2 - 0.001 * i)
    rng = np.random.default_rng(path_points + 10 * contacts)
    for stamp in (0, 123_456_789, 5 * 10**9 + 1):
        f.set_contacts(rng.normal(size=(contacts, 2)), rng.normal(size=(contacts, 2)) * 20)
        msg = f.fill(stamp, rng.normal(size=(4, 2)))
        msg.markers[0].text = "odd"  # strings of every length mod 4 before 8-aligned fields
        msg.markers[0].colors = msg.markers[0].colors + [msg.markers[0].color]
        msg.markers[1].ns = "ns5"
        ours, theirs = marker_array_bytes(msg), bytes(serialize_message(msg))
        assert len(ours) == len(theirs)
        # the same message (float32 colours rounded alike)
        assert deserialize_message(ours, MarkerArray) == deserialize_message(theirs, MarkerArray)
        # every byte but padding: rclpy's bytes decoded and written again by us are ours
        assert marker_array_bytes(deserialize_message(theirs, MarkerArray)) == ours


@pytest.mark.parametrize("path_points", [0, 1, 5, 300])
@pytest.mark.parametrize("contacts", [0, 2])
def test_markers_written_from_their_arrays_are_the_messages_bytes(path_points, contacts):
    """The simulator publishes MarkersFiller.fill_bytes (points written from arrays, the
    static world's markers copied): byte for byte the CDR of fill's message, for a planar
    world and a spatial one, as the path grows past its length and contacts come and go."""
    from arm_msgs_py.cdr import marker_array_bytes
    from arm_msgs_py.convert import MarkersFiller
    from arm_sim.world import Obstacles

    walls = np.array([[[1.45, 1.25], [2.8, 1.25]], [[0.0, 2.5], [0.5, 2.5]]])
    spatial = Obstacles.from_params(
        {
            "obstacles.spheres": [0.5, 0.0, 0.8, 0.05],
            "obstacles.boxes": [0.6, 0, 0.1, 0.2, 0.3, 0.2],
        }
    )
    for make, dim in (
        (lambda: MarkersFiller(walls, walls + 0.05, 200), 2),
        (lambda: MarkersFiller(path_length=50, solids=spatial.primitives()), 3),
    ):
        typed, arrays = make(), make()  # twins: a fill prunes the arrows it drew
        rng = np.random.default_rng(path_points + 7 * contacts)
        for stamp in (0, 123_456_789, 5 * 10**9 + 1):
            for _ in range(path_points):
                xyz = rng.normal(size=3)
                typed.add_path_point(*xyz[:dim])
                arrays.add_path_point(*xyz[:dim])
            c = rng.normal(size=(contacts, 2)), rng.normal(size=(contacts, 2)) * 20
            typed.set_contacts(*c)
            arrays.set_contacts(*c)
            q = rng.normal(size=(4, dim))
            assert arrays.fill_bytes(stamp, q) == marker_array_bytes(typed.fill(stamp, q))
            contacts = 0  # then they end: the arrows are deleted


def test_a_frozen_marker_is_written_as_the_marker_at_either_alignment():
    """A static marker's bytes after its stamp are kept for each alignment it can start at
    (a marker before it whose text, its last string, is longer shifts it by 4)."""
    from visualization_msgs.msg import Marker, MarkerArray

    from arm_msgs_py.cdr import FrozenMarker, marker_array_bytes
    from arm_msgs_py.convert import MarkersFiller

    static = MarkersFiller(np.array([[[0.0, 1.0], [2.0, 1.0]]])).static[0]
    frozen = FrozenMarker(static)
    for n in range(9):  # a marker before it whose text is 0-8 characters long
        before = Marker(text="x" * n)
        for sec in (0, 7):
            static.header.stamp.sec = sec
            plain = marker_array_bytes(MarkerArray(markers=[before, static]))
            assert marker_array_bytes(MarkerArray(markers=[before, frozen])) == plain
    assert sorted(frozen._tails) == [0, 4]
