"""Building the graph's standard messages from numpy (the ``*_msg`` functions).

The per-tick messages (joint states, commands, task errors, setpoints, pose,
clock) are built once by a *filler* and filled in place each tick:
:class:`JointStateFiller` and the others keep one message whose float arrays
are written through numpy views, which costs a fraction of building a new
message (rclpy converts the message when it is published, so reusing it is
safe).  The ``*_msg`` functions use the same fillers for one-off messages.

Reading them back, validated, is :mod:`arm_msgs_py.parse` (pure, shared with
the bag reader).  Times are exact integer nanoseconds on the wire.
"""

from __future__ import annotations

import array
import math
from collections.abc import Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from arm_msgs_py.diagnostics import status_name
from arm_msgs_py.names import WORLD_FRAME, task_error_label
from arm_msgs_py.reference import Reference

__all__ = [
    "ClockFiller",
    "JointStateFiller",
    "PoseFiller",
    "SetpointFiller",
    "TaskErrorsFiller",
    "clock_msg",
    "command_msg",
    "diagnostics_msg",
    "joint_state_msg",
    "markers_msg",
    "pose_msg",
    "seconds_to_time",
    "setpoint_msg",
    "task_errors_msg",
]


def seconds_to_time(t: float) -> Time:
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _stamp(stamp: Time, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def _float_view(msg, field: str, values: int) -> np.ndarray:
    """Set the float64[] ``field`` of ``msg`` to ``values`` zeros and return a numpy view
    of the message's own array (the setter copies; the getter returns the array held)."""
    setattr(msg, field, array.array("d", bytes(8 * values)))
    return np.frombuffer(getattr(msg, field), dtype=float)


class JointStateFiller:
    """One JointState for ``names``, filled in place: position, velocity and effort
    are sent only if ``fields`` names them (a command carries effort only)."""

    def __init__(
        self, names: Sequence[str], fields: Sequence[str] = ("position", "velocity", "effort")
    ) -> None:
        self.msg = JointState()
        self.msg.name = list(names)
        self.views = {}
        for field in fields:
            self.views[field] = _float_view(self.msg, field, len(names))
        self._pos = self.views.get("position")
        self._vel = self.views.get("velocity")
        self._eff = self.views.get("effort")

    def fill(self, stamp_ns: int, position=None, velocity=None, effort=None) -> JointState:
        _stamp(self.msg.header.stamp, stamp_ns)
        if position is not None:
            self._pos[:] = position
        if velocity is not None:
            self._vel[:] = velocity
        if effort is not None:
            self._eff[:] = effort
        return self.msg


class TaskErrorsFiller:
    """/arm/task_errors for a stack: one entry per task coordinate named
    ``<task>/<coordinate>``; position = error X_des - X, velocity = activation h,
    effort = the acceleration asked for (Xdd_ref)."""

    def __init__(self, levels: Sequence[tuple[str, Sequence[str]]]) -> None:
        labels = [task_error_label(name, c) for name, coords in levels for c in coords]
        self.inner = JointStateFiller(labels)

    def fill(self, stamp_ns: int, errors, activations, accelerations) -> JointState:
        return self.inner.fill(stamp_ns, errors, activations, accelerations)


class SetpointFiller:
    """One JointTrajectory point of ``coordinates``, stamped with the time it is for."""

    def __init__(self, coordinates: Sequence[str]) -> None:
        self.msg = JointTrajectory()
        self.msg.joint_names = list(coordinates)
        self.msg.points = [JointTrajectoryPoint(time_from_start=Duration(sec=0, nanosec=0))]
        point = self.msg.points[0]
        m = len(coordinates)
        self._pos = _float_view(point, "positions", m)
        self._vel = _float_view(point, "velocities", m)
        self._acc = _float_view(point, "accelerations", m)

    def fill(self, stamp_ns: int, ref: Reference) -> JointTrajectory:
        _stamp(self.msg.header.stamp, stamp_ns)
        self._pos[:] = ref.position
        self._vel[:] = ref.velocity
        self._acc[:] = ref.acceleration
        return self.msg


class PoseFiller:
    """The end-effector pose in ``world``: position (x, y, 0), rotation theta about +z."""

    def __init__(self) -> None:
        self.msg = PoseStamped()
        self.msg.header.frame_id = WORLD_FRAME

    def fill(self, stamp_ns: int, theta: float, x: float, y: float) -> PoseStamped:
        msg = self.msg
        _stamp(msg.header.stamp, stamp_ns)
        pose = msg.pose
        pose.position.x = float(x)
        pose.position.y = float(y)
        pose.orientation.z = math.sin(0.5 * theta)
        pose.orientation.w = math.cos(0.5 * theta)
        return msg


class ClockFiller:
    def __init__(self) -> None:
        self.msg = Clock()

    def fill(self, stamp_ns: int) -> Clock:
        _stamp(self.msg.clock, stamp_ns)
        return self.msg


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def clock_msg(t: float) -> Clock:
    return ClockFiller().fill(_ns(t))


def joint_state_msg(t: float, names: Sequence[str], q, qd, effort) -> JointState:
    return JointStateFiller(names).fill(_ns(t), q, qd, effort)


def command_msg(t: float, names: Sequence[str], tau) -> JointState:
    """A torque command: effort only."""
    return JointStateFiller(names, ("effort",)).fill(_ns(t), effort=tau)


def setpoint_msg(t: float, ref: Reference) -> JointTrajectory:
    """One trajectory point of the reference's coordinates, stamped with the time it is for."""
    return SetpointFiller(ref.coordinates).fill(_ns(t), ref)


def pose_msg(t: float, theta: float, x: float, y: float) -> PoseStamped:
    """End-effector pose in ``world``: position (x, y, 0), rotation theta about +z."""
    return PoseFiller().fill(_ns(t), theta, x, y)


def task_errors_msg(t: float, levels) -> JointState:
    """Task errors for plotting, as a JointState on /arm/task_errors (see
    :class:`TaskErrorsFiller`) from a stack result's levels."""
    filler = TaskErrorsFiller([(lv.name, lv.coordinates) for lv in levels])
    cat = np.concatenate
    return filler.fill(
        _ns(t),
        cat([lv.error for lv in levels]) if levels else (),
        cat([lv.activation for lv in levels]) if levels else (),
        cat([lv.acceleration for lv in levels]) if levels else (),
    )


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


def markers_msg(
    t: float,
    joint_positions: np.ndarray,
    path: Sequence[tuple[float, float]] = (),
    obstacle_lines: np.ndarray | None = None,
    band_lines: np.ndarray | None = None,
) -> MarkerArray:
    """The arm in ``world``: links (line strip), joints (spheres), end effector, its
    recent path, and the obstacles and their safety band, each given as line pieces
    ``(k, 2, 2)`` [m] (start and end point of each piece)."""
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
    if obstacle_lines is not None and len(obstacle_lines):
        walls = _marker(t, "obstacles", 4, Marker.LINE_LIST, 0.03, _color(0.8, 0.1, 0.1))
        walls.points = _line_points(obstacle_lines)
        out.append(walls)
    if band_lines is not None and len(band_lines):
        band = _marker(t, "safety_band", 5, Marker.LINE_LIST, 0.01, _color(0.8, 0.1, 0.1, 0.5))
        band.points = _line_points(band_lines)
        out.append(band)
    return MarkerArray(markers=out)


def _line_points(lines: np.ndarray) -> list[Point]:
    return [Point(x=float(x), y=float(y)) for x, y in np.asarray(lines, dtype=float).reshape(-1, 2)]


def diagnostics_msg(
    t: float, node: str, level: int, message: str, values: Mapping[str, object]
) -> DiagnosticArray:
    """One status of a node of the graph (name ``arm/<node>``, see :mod:`arm_msgs_py.diagnostics`)."""
    status = DiagnosticStatus(
        level=bytes([int(level)]),
        name=status_name(node),
        message=message,
        hardware_id=node,
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
    )
    arr = DiagnosticArray(status=[status])
    arr.header.stamp = seconds_to_time(t)
    return arr
