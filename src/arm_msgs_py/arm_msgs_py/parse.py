"""Validated reading of the graph's messages into numpy (pure: no ROS import).

Every ``parse_*`` function checks what it converts and raises one typed error,
:class:`MessageError`, whose message names the topic and field and says why
(NaN, wrong length, unknown or missing name, ...).  They read any object with
the message's fields, so the nodes (rclpy messages) and the bag reader
(rosbags messages) share them.  Times are exact integer nanoseconds on the wire.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from arm_msgs_py.names import (
    COMMANDS,
    EE_POSE,
    JOINT_STATES,
    SETPOINT,
    TASK_ERRORS,
    split_task_error_label,
)
from arm_msgs_py.reference import Reference

__all__ = [
    "MAX_ABS",
    "MessageError",
    "TaskErrors",
    "parse_command",
    "parse_joint_state",
    "parse_markers",
    "parse_pose",
    "parse_setpoint",
    "parse_task_errors",
    "rotation_vector",
    "time_to_ns",
    "time_to_seconds",
]

MAX_ABS = 1.0e6  # values beyond this are not physical for this arm (rad, rad/s, N m, m)


class MessageError(ValueError):
    """A message that cannot be used; the text names the topic, the field and the reason."""


def time_to_ns(stamp: Any) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def time_to_seconds(stamp: Any) -> float:
    return time_to_ns(stamp) / 1e9


def _array(topic: str, field: str, values, length: int, required: bool = True) -> np.ndarray | None:
    if isinstance(values, np.ndarray):  # a view of the bytes (arm_msgs_py.cdr)
        values = values.tolist()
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


def _joint_order(topic: str, msg, names: Sequence[str]) -> np.ndarray | slice:
    if len(msg.name) != len(names):
        raise MessageError(f"{topic}: {len(msg.name)} names, expected {len(names)} ({list(names)})")
    return _order(topic, msg.name, names)


def parse_joint_state(msg, names: Sequence[str], topic: str = JOINT_STATES):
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


def parse_command(msg, names: Sequence[str], topic: str = COMMANDS):
    """``(stamp_ns, tau)`` in the order of ``names``; MessageError if unusable."""
    idx = _joint_order(topic, msg, names)
    tau = _array(topic, "effort", msg.effort, len(names))
    return time_to_ns(msg.header.stamp), tau[idx]


def parse_setpoint(msg, known: Sequence[str], topic: str = SETPOINT) -> tuple[int, Reference]:
    """``(stamp_ns, Reference)``; velocities/accelerations may be empty (zero)."""
    names = tuple(str(n) for n in msg.joint_names)
    if not names:
        raise MessageError(f"{topic}: joint_names is empty")
    if len(set(names)) != len(names):
        raise MessageError(f"{topic}: duplicate names in {list(names)}")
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
    return time_to_ns(msg.header.stamp), Reference(names, pos, vel, acc)


def parse_pose(msg, topic: str = EE_POSE) -> tuple[int, np.ndarray, np.ndarray]:
    """``(stamp_ns, position (3,), orientation (4,))`` of a PoseStamped, the orientation a
    unit quaternion ``(x, y, z, w)`` (MessageError if it is not one, to 1e-6)."""
    p, o = msg.pose.position, msg.pose.orientation
    vals = _array(topic, "pose", [p.x, p.y, p.z, o.x, o.y, o.z, o.w], 7)
    norm = float(np.linalg.norm(vals[3:]))
    if abs(norm - 1.0) > 1e-6:
        raise MessageError(f"{topic}: pose orientation is not a unit quaternion (norm {norm:g})")
    return time_to_ns(msg.header.stamp), vals[:3], vals[3:]


def rotation_vector(quaternion) -> np.ndarray:
    """The rotation vector (3,) [rad] of a unit quaternion ``(x, y, z, w)``: its angle
    in [0, pi] times its axis."""
    x, y, z, w = (float(v) for v in quaternion)
    if w < 0.0:  # the same rotation, the angle in [0, pi]
        x, y, z, w = -x, -y, -z, -w
    s = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(s, w)
    k = angle / s if s > 1e-12 else 2.0  # angle / sin(angle / 2) -> 2
    return np.array([k * x, k * y, k * z])


class TaskErrors(NamedTuple):
    """One /arm/task_errors message: per entry its task and coordinate, the error
    X_des - X, the activation h and the acceleration asked for."""

    stamp_ns: int
    labels: tuple[tuple[str, str], ...]
    error: np.ndarray
    activation: np.ndarray
    acceleration: np.ndarray


def parse_task_errors(msg, topic: str = TASK_ERRORS) -> TaskErrors:
    try:
        labels = tuple(split_task_error_label(str(n)) for n in msg.name)
    except ValueError as exc:
        raise MessageError(str(exc)) from exc
    m = len(labels)
    return TaskErrors(
        time_to_ns(msg.header.stamp),
        labels,
        _array(topic, "position", msg.position, m),
        _array(topic, "velocity", msg.velocity, m),
        _array(topic, "effort", msg.effort, m),
    )


def parse_markers(msg) -> dict[str, np.ndarray]:
    """``{namespace: (k, 2) points}`` of a MarkerArray (a marker with one pose and no
    points gives its position)."""
    out: dict[str, np.ndarray] = {}
    for m in msg.markers:
        pts = [(p.x, p.y) for p in m.points] or [(m.pose.position.x, m.pose.position.y)]
        out[str(m.ns)] = np.array(pts, dtype=float).reshape(-1, 2)
    return out
