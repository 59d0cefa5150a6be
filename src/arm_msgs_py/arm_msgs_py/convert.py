"""Building the graph's standard messages from numpy (the ``*_msg`` functions).

Reading them back, validated, is :mod:`arm_msgs_py.parse` (pure, shared with
the bag reader).  Times are exact integer nanoseconds on the wire.
"""

from __future__ import annotations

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


def command_msg(t: float, names: Sequence[str], tau) -> JointState:
    """A torque command: effort only."""
    return joint_state_msg(t, names, (), (), tau)


def setpoint_msg(t: float, ref: Reference) -> JointTrajectory:
    """One trajectory point of the reference's coordinates, stamped with the time it is for."""
    msg = JointTrajectory()
    msg.header.stamp = seconds_to_time(t)
    msg.joint_names = list(ref.coordinates)
    msg.points = [
        JointTrajectoryPoint(
            positions=ref.position.tolist(),
            velocities=ref.velocity.tolist(),
            accelerations=ref.acceleration.tolist(),
            time_from_start=Duration(sec=0, nanosec=0),
        )
    ]
    return msg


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
            msg.name.append(task_error_label(level.name, coord))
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
