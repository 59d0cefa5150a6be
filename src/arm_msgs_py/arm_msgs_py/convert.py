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
from types import SimpleNamespace

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from arm_msgs_py.cdr import FrozenMarker, marker_array_bytes
from arm_msgs_py.diagnostics import status_name
from arm_msgs_py.markers import color as _color
from arm_msgs_py.markers import marker as _marker
from arm_msgs_py.markers import solid_markers
from arm_msgs_py.names import WORLD_FRAME, task_error_label
from arm_msgs_py.reference import Reference

__all__ = [
    "ClockFiller",
    "JointStateFiller",
    "MarkersFiller",
    "PoseFiller",
    "SetpointFiller",
    "TaskErrorsFiller",
    "WrenchFiller",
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
    """The end-effector pose in ``world``: its origin and orientation (a unit quaternion
    x, y, z, w; a robot model's ``pose``)."""

    def __init__(self) -> None:
        self.msg = PoseStamped()
        self.msg.header.frame_id = WORLD_FRAME

    def fill(self, stamp_ns: int, position, quaternion) -> PoseStamped:
        msg = self.msg
        _stamp(msg.header.stamp, stamp_ns)
        pose = msg.pose
        p, o = pose.position, pose.orientation
        p.x, p.y, p.z = (float(v) for v in position)
        o.x, o.y, o.z, o.w = (float(v) for v in quaternion)
        return msg


class WrenchFiller:
    """The net contact force on the arm in ``world``: force (fx, fy, 0) [N], and its
    moment about the base, (0, 0, mz) [N m]."""

    def __init__(self) -> None:
        self.msg = WrenchStamped()
        self.msg.header.frame_id = WORLD_FRAME

    def fill(self, stamp_ns: int, points: np.ndarray, forces: np.ndarray) -> WrenchStamped:
        msg = self.msg
        _stamp(msg.header.stamp, stamp_ns)
        fx = fy = mz = 0.0
        for (x, y), (f, g) in zip(np.asarray(points).tolist(), np.asarray(forces).tolist()):
            fx += f
            fy += g
            mz += x * g - y * f
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = fx, fy, mz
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
    """A JointState of any field lengths (the fillers are for the fixed per-tick shapes;
    this builds whatever it is given, malformed test messages included)."""
    msg = JointStateFiller(names, ()).fill(_ns(t))
    msg.position = [float(v) for v in q]
    msg.velocity = [float(v) for v in qd]
    msg.effort = [float(v) for v in effort]
    return msg


def command_msg(t: float, names: Sequence[str], tau) -> JointState:
    """A torque command: effort only."""
    return joint_state_msg(t, names, (), (), tau)


def setpoint_msg(t: float, ref: Reference) -> JointTrajectory:
    """One trajectory point of the reference's coordinates, stamped with the time it is for."""
    return SetpointFiller(ref.coordinates).fill(_ns(t), ref)


def pose_msg(t: float, theta: float, x: float, y: float) -> PoseStamped:
    """End-effector pose in ``world``: position (x, y, 0), rotation theta about +z."""
    h = 0.5 * float(theta)
    return PoseFiller().fill(_ns(t), (x, y, 0.0), (0.0, 0.0, math.sin(h), math.cos(h)))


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


CONTACT_ARROW_SCALE = 0.02  # [m/N]: a 20 N contact force is drawn 0.4 m long


class MarkersFiller:
    """/arm/markers for a world: the obstacles and their safety band (line pieces
    ``(k, 2, 2)`` [m], built once: the world is static) and, each fill, the arm's
    links (line strip), joints (spheres), end effector and its recent path (at most
    ``path_length`` points, added with :meth:`add_path_point`)."""

    def __init__(
        self,
        obstacle_lines: np.ndarray | None = None,
        band_lines: np.ndarray | None = None,
        path_length: int = 200,
        solids: Sequence[tuple] = (),
    ) -> None:
        self.links = _marker("links", 0, Marker.LINE_STRIP, 0.04, _color(0.2, 0.45, 0.85))
        self.joints = _marker("joints", 1, Marker.SPHERE_LIST, 0.08, _color(0.15, 0.15, 0.15))
        self.ee = _marker("end_effector", 2, Marker.SPHERE, 0.07, _color(0.9, 0.5, 0.1))
        self.trail = _marker("path", 3, Marker.LINE_STRIP, 0.01, _color(0.9, 0.5, 0.1, 0.6))
        # the path: a ring of points [m], the newest at _path_n - 1 (mod its length)
        self._path = np.zeros((max(0, int(path_length)), 3))
        self._path_n = 0
        self.contacts = _marker("contacts", 6, Marker.SPHERE_LIST, 0.05, _color(0.95, 0.1, 0.6))
        self.arrows: list[Marker] = []
        self._arrows_drawn = 0
        self.static = []
        if obstacle_lines is not None and len(obstacle_lines):
            walls = _marker("obstacles", 4, Marker.LINE_LIST, 0.03, _color(0.8, 0.1, 0.1))
            walls.points = _line_points(obstacle_lines)
            self.static.append(walls)
        if band_lines is not None and len(band_lines):
            band = _marker("safety_band", 5, Marker.LINE_LIST, 0.01, _color(0.8, 0.1, 0.1, 0.5))
            band.points = _line_points(band_lines)
            self.static.append(band)
        self.static += solid_markers(solids)
        # the same, for fill_bytes: written once, only their stamps change
        self._static_frozen = [FrozenMarker(m) for m in self.static]

    def add_path_point(self, x: float, y: float, z: float = 0.0) -> None:
        if len(self._path):
            self._path[self._path_n % len(self._path)] = (x, y, z)
            self._path_n += 1

    def path_points(self) -> np.ndarray:
        """The path drawn, oldest first: ``(k, 3)`` [m]."""
        k, n = len(self._path), self._path_n
        if n <= k:
            return self._path[:n].copy()
        return np.roll(self._path, -(n % k), axis=0)

    def set_contacts(self, points: np.ndarray, forces: np.ndarray) -> None:
        """The contacts to draw with the next fill: a sphere at each point and an arrow of
        its force (:data:`CONTACT_ARROW_SCALE` m per N); the arrows of contacts that ended
        are deleted."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2).tolist()
        fs = np.asarray(forces, dtype=float).reshape(-1, 2).tolist()
        self.contacts.points = [Point(x=x, y=y) for x, y in pts]
        arrows = []
        for k, ((x, y), (fx, fy)) in enumerate(zip(pts, fs)):
            a = _marker("contact_forces", 10 + k, Marker.ARROW, 0.0, _color(0.95, 0.1, 0.6))
            a.scale.x, a.scale.y, a.scale.z = 0.02, 0.05, 0.06  # shaft, head diameter, head
            a.points = [
                Point(x=x, y=y),
                Point(x=x + CONTACT_ARROW_SCALE * fx, y=y + CONTACT_ARROW_SCALE * fy),
            ]
            arrows.append(a)
        for k in range(len(arrows), self._arrows_drawn):
            gone = _marker("contact_forces", 10 + k, Marker.ARROW, 0.0, _color(0, 0, 0))
            gone.action = Marker.DELETE
            arrows.append(gone)
        self._arrows_drawn = len(pts)
        self.arrows = arrows

    def fill(self, stamp_ns: int, joint_positions: np.ndarray) -> MarkerArray:
        """The markers now, a message."""
        return MarkerArray(markers=self._markers(stamp_ns, joint_positions, arrays=False))

    def fill_bytes(self, stamp_ns: int, joint_positions: np.ndarray) -> bytes:
        """The markers now, serialized: the bytes of :meth:`fill`'s message
        (:func:`arm_msgs_py.cdr.marker_array_bytes`, tested), written from the point arrays
        without a ``Point`` for each (a 200-point path took 0.3 ms that way)."""
        markers = self._markers(stamp_ns, joint_positions, arrays=True)
        return marker_array_bytes(SimpleNamespace(markers=markers))

    def _markers(self, stamp_ns: int, joint_positions: np.ndarray, arrays: bool) -> list:
        at = np.asarray(joint_positions, dtype=float)  # (n+1, 2) planar, (n+1, 3) spatial
        xyz = np.zeros((len(at), 3))
        xyz[:, : min(3, at.shape[1])] = at[:, :3]
        path = self.path_points()
        e = self.ee.pose.position
        e.x, e.y, e.z = (float(v) for v in xyz[-1])
        if arrays:
            out = [_WithPoints(self.links, xyz), _WithPoints(self.joints, xyz[:-1]), self.ee]
            trail = _WithPoints(self.trail, path)
            static = self._static_frozen
        else:
            points = _points(xyz)
            self.links.points, self.joints.points = points, points[:-1]
            self.trail.points = _points(path)
            out, trail, static = [self.links, self.joints, self.ee], self.trail, self.static
        if len(path) >= 2:
            out.append(trail)
        out.extend(static)
        extra = []
        if self.arrows or self.contacts.points:
            extra = [self.contacts, *self.arrows]  # (contacts empty once: an ended contact's)
            self.arrows = [a for a in self.arrows if a.action == Marker.ADD]
        for m in (self.links, self.joints, self.ee, self.trail, *self.static, *extra):
            _stamp(m.header.stamp, stamp_ns)
        return out + extra


class _WithPoints:
    """A marker whose ``points`` are an ``(k, 3)`` array (for the CDR writer), its other
    fields the marker's own."""

    __slots__ = ("_m", "points")

    def __init__(self, marker, points) -> None:
        self._m, self.points = marker, points

    def __getattr__(self, name: str):
        return getattr(self._m, name)


def _points(xyz: np.ndarray) -> list[Point]:
    return [Point(x=x, y=y, z=z) for x, y, z in xyz.tolist()]


def markers_msg(
    t: float,
    joint_positions: np.ndarray,
    path: Sequence[tuple[float, float]] = (),
    obstacle_lines: np.ndarray | None = None,
    band_lines: np.ndarray | None = None,
) -> MarkerArray:
    """The arm in ``world`` (see :class:`MarkersFiller`), once."""
    filler = MarkersFiller(obstacle_lines, band_lines, len(path))
    for x, y in path:
        filler.add_path_point(x, y)
    return filler.fill(_ns(t), joint_positions)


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
