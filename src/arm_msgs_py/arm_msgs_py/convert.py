"""Validated conversion between the graph's standard messages and numpy.

Every ``parse_*`` function checks what it converts and raises one typed error,
:class:`MessageError`, whose message names the topic and field and says why
(NaN, wrong length, unknown or missing name, ...).  Every ``*_msg`` function
builds a message from arrays.  Times are exact integer nanoseconds on the wire.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from arm_msgs_py.names import COMMANDS, JOINT_STATES, SETPOINT, WORLD_FRAME

__all__ = [
    "MessageError",
    "clock_msg",
    "command_msg",
    "joint_state_msg",
    "markers_msg",
    "parse_command",
    "parse_joint_state",
    "parse_setpoint",
    "pose_msg",
    "safety_band_outline",
    "seconds_to_time",
    "setpoint_msg",
    "task_errors_msg",
    "time_to_seconds",
]

MAX_ABS = 1.0e6  # values beyond this are not physical for this arm (rad, rad/s, N m, m)


class MessageError(ValueError):
    """A message that cannot be used; the text names the topic, the field and the reason."""


def seconds_to_time(t: float) -> Time:
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_to_seconds(stamp: Time) -> float:
    return (stamp.sec * 1_000_000_000 + stamp.nanosec) / 1e9


def time_to_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _array(topic: str, field: str, values, length: int, required: bool = True) -> np.ndarray | None:
    if len(values) == length and length and all(-MAX_ABS <= v <= MAX_ABS for v in values):
        return np.array(values, dtype=float)  # the common, valid case (NaN fails the test)
    arr = np.asarray(values, dtype=float)
    if arr.size == 0 and not required:
        return None
    if arr.shape != (length,):
        raise MessageError(f"{topic}: {field} has {arr.size} values, expected {length}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise MessageError(f"{topic}: {field}[{bad[0]}] is {arr[bad[0]]} (values must be finite)")
    big = np.flatnonzero(np.abs(arr) > MAX_ABS)
    if big.size:
        raise MessageError(f"{topic}: {field}[{big[0]}] = {arr[big[0]]:g} is beyond +-{MAX_ABS:g}")
    return arr


def _order(topic: str, names: Sequence[str], expected: Sequence[str]) -> np.ndarray | slice:
    """Index array mapping ``expected`` order into the message's ``names``."""
    names = list(names)
    if names == list(expected):
        return slice(None)
    if len(set(names)) != len(names):
        raise MessageError(f"{topic}: duplicate names in {names}")
    unknown = [n for n in names if n not in expected]
    if unknown:
        raise MessageError(f"{topic}: unknown name(s) {unknown}; expected {list(expected)}")
    missing = [n for n in expected if n not in names]
    if missing:
        raise MessageError(f"{topic}: missing name(s) {missing}")
    return np.array([names.index(n) for n in expected])


def clock_msg(t: float) -> Clock:
    return Clock(clock=seconds_to_time(t))


def joint_state_msg(t: float, names: Sequence[str], q, qd, effort) -> JointState:
    msg = JointState()
    msg.header.stamp = seconds_to_time(t)
    msg.name = list(names)
    msg.position = [float(v) for v in q]
    msg.velocity = [float(v) for v in qd]
    msg.effort = [float(v) for v in effort]
    return msg


def _joint_order(topic: str, msg: JointState, names: Sequence[str]) -> np.ndarray | slice:
    if len(msg.name) != len(names):
        raise MessageError(f"{topic}: {len(msg.name)} names, expected {len(names)} ({list(names)})")
    return _order(topic, msg.name, names)


def parse_joint_state(msg: JointState, names: Sequence[str], topic: str = JOINT_STATES):
    """``(t, q, qd, effort or None)`` in the order of ``names``; MessageError if unusable."""
    n = len(names)
    idx = _joint_order(topic, msg, names)
    q = _array(topic, "position", msg.position, n)
    qd = _array(topic, "velocity", msg.velocity, n)
    effort = _array(topic, "effort", msg.effort, n, required=False)
    return (
        time_to_seconds(msg.header.stamp),
        q[idx],
        qd[idx],
        None if effort is None else effort[idx],
    )


def command_msg(t: float, names: Sequence[str], tau) -> JointState:
    """A torque command: effort only."""
    return joint_state_msg(t, names, (), (), tau)


def parse_command(msg: JointState, names: Sequence[str], topic: str = COMMANDS):
    """``(stamp_ns, tau)`` in the order of ``names``; MessageError if unusable."""
    idx = _joint_order(topic, msg, names)
    tau = _array(topic, "effort", msg.effort, len(names))
    return time_to_ns(msg.header.stamp), tau[idx]


def setpoint_msg(t: float, setpoint: Mapping[str, tuple[float, float, float]]) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.stamp = seconds_to_time(t)
    msg.joint_names = list(setpoint)
    values = list(setpoint.values())
    msg.points = [
        JointTrajectoryPoint(
            positions=[float(v[0]) for v in values],
            velocities=[float(v[1]) for v in values],
            accelerations=[float(v[2]) for v in values],
            time_from_start=Duration(sec=0, nanosec=0),
        )
    ]
    return msg


def parse_setpoint(msg: JointTrajectory, known: Sequence[str], topic: str = SETPOINT):
    """``(stamp_ns, {name: (pos, vel, acc)})``; velocities/accelerations may be empty (zero)."""
    names = list(msg.joint_names)
    if not names:
        raise MessageError(f"{topic}: joint_names is empty")
    if len(set(names)) != len(names):
        raise MessageError(f"{topic}: duplicate names in {names}")
    unknown = [n for n in names if n not in known]
    if unknown:
        raise MessageError(f"{topic}: unknown coordinate(s) {unknown}; known: {list(known)}")
    if len(msg.points) != 1:
        raise MessageError(f"{topic}: expected exactly one point, got {len(msg.points)}")
    pt = msg.points[0]
    m = len(names)
    pos = _array(topic, "points[0].positions", pt.positions, m)
    vel = _array(topic, "points[0].velocities", pt.velocities, m, required=False)
    acc = _array(topic, "points[0].accelerations", pt.accelerations, m, required=False)
    vel = np.zeros(m) if vel is None else vel
    acc = np.zeros(m) if acc is None else acc
    return time_to_ns(msg.header.stamp), {
        n: (float(pos[i]), float(vel[i]), float(acc[i])) for i, n in enumerate(names)
    }


def pose_msg(t: float, theta: float, x: float, y: float) -> PoseStamped:
    """End-effector pose in ``world``: position (x, y, 0), rotation theta about +z."""
    msg = PoseStamped()
    msg.header.stamp = seconds_to_time(t)
    msg.header.frame_id = WORLD_FRAME
    msg.pose.position.x = float(x)
    msg.pose.position.y = float(y)
    msg.pose.orientation.z = math.sin(0.5 * theta)
    msg.pose.orientation.w = math.cos(0.5 * theta)
    return msg


def task_errors_msg(t: float, levels) -> JointState:
    """Task errors for plotting, as a JointState on /arm/task_errors: one entry per task
    coordinate named ``<task>/<coordinate>``; position = error X_des - X, velocity =
    activation h, effort = the acceleration asked for (Xdd_ref)."""
    msg = JointState()
    msg.header.stamp = seconds_to_time(t)
    for level in levels:
        for i, coord in enumerate(level.coordinates):
            msg.name.append(f"{level.name}/{coord}")
            msg.position.append(float(level.error[i]))
            msg.velocity.append(float(level.activation[i]))
            msg.effort.append(float(level.acceleration[i]))
    return msg


def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _marker(t: float, ns: str, mid: int, kind: int, scale: float, color: ColorRGBA) -> Marker:
    m = Marker()
    m.header.stamp = seconds_to_time(t)
    m.header.frame_id = WORLD_FRAME
    m.ns = ns
    m.id = mid
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    m.color = color
    return m


def safety_band_outline(
    seg: np.ndarray, beta: float, infinite: bool, points: int = 16
) -> list[tuple[float, float]]:
    """The closed outline at distance beta around a segment (a capsule), or the two lines."""
    p1, p2 = seg[:2], seg[2:]
    a = (p2 - p1) / np.linalg.norm(p2 - p1)
    nrm = np.array([-a[1], a[0]])
    if infinite:
        ext = 10.0 * a
        return [
            tuple(p1 - ext + beta * nrm),
            tuple(p2 + ext + beta * nrm),
            tuple(p2 + ext - beta * nrm),
            tuple(p1 - ext - beta * nrm),
        ]
    base = math.atan2(nrm[1], nrm[0])
    out = []
    for i in range(points + 1):  # around p2, from +n to -n
        ang = base - math.pi * i / points
        out.append(tuple(p2 + beta * np.array([math.cos(ang), math.sin(ang)])))
    for i in range(points + 1):  # around p1, from -n to +n
        ang = base + math.pi - math.pi * i / points
        out.append(tuple(p1 + beta * np.array([math.cos(ang), math.sin(ang)])))
    out.append(out[0])
    return out


def markers_msg(
    t: float,
    joint_positions: np.ndarray,
    path: Sequence[tuple[float, float]] = (),
    segments: np.ndarray | None = None,
    safety_distance: float = 0.0,
    infinite_lines: bool = False,
) -> MarkerArray:
    """The arm in ``world``: links (line strip), joints (spheres), end effector, its
    recent path, obstacle segments and their safety band."""
    links = _marker(t, "links", 0, Marker.LINE_STRIP, 0.04, _color(0.2, 0.45, 0.85))
    links.points = [Point(x=float(x), y=float(y)) for x, y in joint_positions]
    joints = _marker(t, "joints", 1, Marker.SPHERE_LIST, 0.08, _color(0.15, 0.15, 0.15))
    joints.points = links.points[:-1]
    ee = _marker(t, "end_effector", 2, Marker.SPHERE, 0.07, _color(0.9, 0.5, 0.1))
    ee.pose.position = Point(x=float(joint_positions[-1][0]), y=float(joint_positions[-1][1]))
    trail = _marker(t, "path", 3, Marker.LINE_STRIP, 0.01, _color(0.9, 0.5, 0.1, 0.6))
    trail.points = [Point(x=float(x), y=float(y)) for x, y in path]
    out = [links, joints, ee]
    if len(trail.points) >= 2:
        out.append(trail)
    if segments is not None and len(segments):
        walls = _marker(t, "obstacles", 4, Marker.LINE_LIST, 0.03, _color(0.8, 0.1, 0.1))
        band = _marker(t, "safety_band", 5, Marker.LINE_LIST, 0.01, _color(0.8, 0.1, 0.1, 0.5))
        for seg in np.asarray(segments, dtype=float).reshape(-1, 4):
            p1, p2 = seg[:2], seg[2:]
            if infinite_lines:
                d = (p2 - p1) / np.linalg.norm(p2 - p1) * 10.0
                p1, p2 = p1 - d, p2 + d
            walls.points += [
                Point(x=float(p1[0]), y=float(p1[1])),
                Point(x=float(p2[0]), y=float(p2[1])),
            ]
            outline = safety_band_outline(seg, safety_distance, infinite_lines)
            if infinite_lines:
                pairs = [(outline[0], outline[1]), (outline[2], outline[3])]
            else:
                pairs = list(zip(outline[:-1], outline[1:]))
            for a, b in pairs:
                band.points += [Point(x=a[0], y=a[1]), Point(x=b[0], y=b[1])]
        out += [walls, band]
    return MarkerArray(markers=out)
