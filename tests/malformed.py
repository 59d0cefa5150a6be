"""Systematically generated malformed messages for every input boundary of the graph.

Each generator yields ``(description, message)``: every field x every kind of
damage (NaN, +-Inf, huge values, wrong lengths, unknown / missing / duplicate
names, empty messages, stamps out of order or from the future).
"""

from __future__ import annotations

import itertools
import math

from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from arm_msgs_py.convert import joint_state_msg, seconds_to_time

BAD_VALUES = [math.nan, math.inf, -math.inf, 1e300]
JOINTS = ["joint1", "joint2", "joint3"]


_js = joint_state_msg


def joint_states(t: float = 0.0):
    """Malformed /joint_states (and a future stamp when ``t`` is large)."""
    good = {"position": [0.1, 0.2, 0.3], "velocity": [0.0, 0.1, 0.2], "effort": [1.0, 2.0, 3.0]}
    for field in ("position", "velocity", "effort"):
        for i, v in itertools.product(range(3), BAD_VALUES):
            vals = dict(good)
            vals[field] = list(good[field])
            vals[field][i] = v
            yield (
                f"{field}[{i}]={v}",
                _js(t, JOINTS, vals["position"], vals["velocity"], vals["effort"]),
            )
        for length in (1, 2, 4):
            vals = dict(good)
            vals[field] = [0.0] * length
            yield (
                f"{field} length {length}",
                _js(t, JOINTS, vals["position"], vals["velocity"], vals["effort"]),
            )
    for names in (
        ["joint1", "joint2"],
        ["joint1", "joint2", "joint3", "joint4"],
        ["joint1", "joint2", "jointX"],
        ["joint1", "joint1", "joint2"],
    ):
        yield f"names {names}", _js(t, names, [0.0] * len(names), [0.0] * len(names), [])
    yield "empty message", JointState()


def joint_states_bad_stamps(now: float):
    yield "stamp from the future", _js(now + 1000.0, JOINTS, [0.1, 0.2, 0.3], [0.0, 0.0, 0.0], [])
    yield "stamp in the past", _js(0.0, JOINTS, [0.1, 0.2, 0.3], [0.0, 0.0, 0.0], [])


def commands(t: float = 0.0):
    """Malformed /arm/joint_commands."""
    for i, v in itertools.product(range(3), BAD_VALUES):
        e = [1.0, 2.0, 3.0]
        e[i] = v
        yield f"effort[{i}]={v}", _js(t, JOINTS, [], [], e)
    for length in (0, 1, 2, 4):
        yield f"effort length {length}", _js(t, JOINTS, [], [], [0.0] * length)
    for names in (["a", "b", "c"], ["joint1", "joint2"], ["joint1", "joint1", "joint3"]):
        yield f"names {names}", _js(t, names, [], [], [0.0] * len(names))
    yield "empty message", JointState()


def commands_bad_stamps(now: float):
    yield "stamp from the future", _js(now + 1000.0, JOINTS, [], [], [1.0, 1.0, 1.0])
    yield "stamp in the past", _js(0.0, JOINTS, [], [], [1.0, 1.0, 1.0])


def _traj(names, positions, velocities=None, points=1, t=0.0):
    m = JointTrajectory()
    m.header.stamp = seconds_to_time(t)
    m.joint_names = list(names)
    m.points = [
        JointTrajectoryPoint(positions=positions, velocities=velocities or [])
        for _ in range(points)
    ]
    return m


def setpoints(t: float = 0.0):
    """Malformed /arm/setpoint."""
    yield "no names", _traj([], [], t=t)
    yield "unknown coordinate", _traj(["x", "z"], [1.0, 2.0], t=t)
    yield "duplicate names", _traj(["x", "x"], [1.0, 2.0], t=t)
    yield "no point", _traj(["x"], [1.0], points=0, t=t)
    yield "two points", _traj(["x"], [1.0], points=2, t=t)
    yield "positions length", _traj(["x", "y"], [1.0], t=t)
    yield "velocities length", _traj(["x", "y"], [1.0, 2.0], [0.0], t=t)
    for v in BAD_VALUES:
        yield f"position {v}", _traj(["theta", "x"], [0.0, v], t=t)
        yield f"velocity {v}", _traj(["theta", "x"], [0.0, 0.0], [v, 0.0], t=t)
    yield "empty message", JointTrajectory()
