"""A whole trajectory from outside the graph: a ``trajectory_msgs/JointTrajectory`` on
``/arm/joint_trajectory``, as joint_trajectory_controller's topic interface takes one
(pure: numpy, no ROS import).

:func:`parse_trajectory_input` reads the message (any object with its fields: an rclpy
message or a bag's); :func:`plan_through_points` makes the trajectory node's new plan:

* ``joint_names`` name the arm's joints (``joint1``.., or a URDF's names) or its
  operational coordinates (``theta, x, y``; a spatial arm's ``x, y, z, rx, ry, rz``),
  never both kinds in one message, each one the trajectory node drives; those not named
  come to rest where they are;
* ``points[i].time_from_start`` from ``header.stamp`` (0: from the plan's next period),
  strictly increasing, the first after the start;
* ``positions`` at each point, ``velocities`` at each point or at none (then Craig's
  heuristic, the last point at rest); ``accelerations`` are checked, not used: the
  node's ``kind`` (cubic, quintic) sets them;
* the new plan leaves the running one at ``t`` (the last setpoint published: those
  before stay) with its position and velocity there, and goes through the points with
  the same law as the scenario's own trajectory.

Anything else is refused with the reason and changes nothing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from arm_control.goals import GoalError
from arm_control.rotation_path import ROTATION
from arm_control.trajectories import Trajectory
from arm_msgs_py.names import JOINT_TRAJECTORY
from arm_msgs_py.paramspec import did_you_mean
from arm_msgs_py.parse import MAX_ABS, MessageError, time_to_ns

__all__ = ["TrajectoryInput", "parse_trajectory_input", "plan_through_points"]


class TrajectoryInput(NamedTuple):
    stamp_ns: int  # header.stamp: the points' time origin [ns of sim time]; 0: now
    names: tuple[str, ...]
    times: np.ndarray  # (k,) time_from_start of each point [s]
    positions: np.ndarray  # (k, m)
    velocities: np.ndarray | None  # (k, m), or None: automatic


def _duration_s(d) -> float:
    return int(d.sec) + int(d.nanosec) * 1e-9


def _values(field: str, values, m: int, required: bool) -> np.ndarray | None:
    arr = np.asarray(values.tolist() if isinstance(values, np.ndarray) else list(values), float)
    if arr.size == 0 and not required:
        return None
    if arr.shape != (m,):
        raise MessageError(
            f"{JOINT_TRAJECTORY}: {field} has {arr.size} values, expected {m} (one per name)"
        )
    bad = np.flatnonzero(~np.isfinite(arr) | (np.abs(arr) > MAX_ABS))
    if bad.size:
        raise MessageError(
            f"{JOINT_TRAJECTORY}: {field}[{bad[0]}] is {arr[bad[0]]} (values must be finite, "
            f"within +-{MAX_ABS:g})"
        )
    return arr


def parse_trajectory_input(msg) -> TrajectoryInput:
    """The message's names, times and values, checked (MessageError with the reason)."""
    topic = JOINT_TRAJECTORY
    names = tuple(str(n) for n in msg.joint_names)
    if not names:
        raise MessageError(f"{topic}: joint_names is empty")
    if len(set(names)) != len(names):
        raise MessageError(f"{topic}: duplicate names in {list(names)}")
    if not msg.points:
        raise MessageError(f"{topic}: no points")
    m = len(names)
    times, positions, velocities = [], [], []
    for i, pt in enumerate(msg.points):
        times.append(_duration_s(pt.time_from_start))
        positions.append(_values(f"points[{i}].positions", pt.positions, m, True))
        velocities.append(_values(f"points[{i}].velocities", pt.velocities, m, False))
        _values(f"points[{i}].accelerations", pt.accelerations, m, False)
    given = [v is not None for v in velocities]
    if any(given) and not all(given):
        raise MessageError(
            f"{topic}: velocities at points {[i for i, g in enumerate(given) if g]} only: give "
            "them at every point or at none (automatic)"
        )
    t = np.array(times)
    if t[0] <= 0.0:
        raise MessageError(
            f"{topic}: points[0].time_from_start is {t[0]:g} s: it must be > 0 (the motion "
            "starts where the plan is at the next period, and takes time to get there)"
        )
    if np.any(np.diff(t) <= 0.0):
        k = int(np.flatnonzero(np.diff(t) <= 0.0)[0])
        raise MessageError(
            f"{topic}: time_from_start must increase from point to point: points[{k + 1}] at "
            f"{t[k + 1]:g} s is not after points[{k}] at {t[k]:g} s"
        )
    return TrajectoryInput(
        time_to_ns(msg.header.stamp),
        names,
        t,
        np.array(positions),
        np.array(velocities) if all(given) else None,
    )


def plan_through_points(
    current: Trajectory,
    t: float,
    inp: TrajectoryInput,
    joints: Sequence[str],
    operational: Sequence[str],
) -> Trajectory:
    """The plan that leaves ``current`` at ``t`` [s] and goes through the points of
    ``inp`` (module doc); ``joints`` and ``operational`` are the arm's coordinate names
    of each kind.  GoalError with the reason if it cannot be taken."""
    names = inp.names
    known = (*joints, *operational)
    unknown = [n for n in names if n not in known]
    if unknown:
        hint = did_you_mean(unknown[0], known)
        raise GoalError(
            f"unknown name(s) {unknown}{hint}: the arm's joints are {list(joints)}, its "
            f"operational coordinates {list(operational)}"
        )
    kinds = {"joints": [n for n in names if n in joints],
             "operational coordinates": [n for n in names if n in operational]}  # fmt: skip
    if all(kinds.values()):
        raise GoalError(
            f"mixed kinds: joints {kinds['joints']} and operational coordinates "
            f"{kinds['operational coordinates']}: one kind per trajectory"
        )
    coords = current.coordinates
    missing = [n for n in names if n not in coords]
    if missing:
        raise GoalError(
            f"{missing}: the trajectory node drives {list(coords)} (its coordinates "
            "parameter): name those, or set coordinates to the ones to drive"
        )
    start_t = inp.stamp_ns / 1e9 if inp.stamp_ns > 0 else t
    if start_t + inp.times[0] <= t:
        raise GoalError(
            f"header.stamp {start_t:.6f} s + time_from_start {inp.times[0]:g} s is not after "
            f"the plan's next period (t = {t:.6f} s): stamp 0 means from now"
        )
    if not math.isfinite(start_t):
        raise GoalError(f"header.stamp: must be finite, got {start_t}")
    now = current.sample(t)
    cols = [coords.index(n) for n in names]
    k = inp.times.size
    W = np.repeat(now.position[None, :], k + 1, axis=0)
    W[1:, cols] = inp.positions
    times = np.concatenate([[t], start_t + inp.times])
    rot = [coords.index(c) for c in ROTATION if c in coords]
    if inp.velocities is None:
        V = Trajectory._heuristic_velocities(times, W)
        V[-1] = 0.0
    else:
        V = np.zeros_like(W)
        V[1:, cols] = inp.velocities
    V[0] = now.velocity  # the setpoints stay continuous
    unnamed = [i for i in range(len(coords)) if i not in cols]
    V[1:, unnamed] = 0.0  # the others come to rest where they are
    if rot:
        if inp.velocities is not None and np.any(V[1:, rot] != 0.0):
            raise GoalError(
                "velocities: an orientation passes its points at rest (0 for rx, ry, rz)"
            )
        V[:, rot] = 0.0
    try:
        return Trajectory(coords, times, W, V, current.kind)
    except ValueError as exc:
        raise GoalError(str(exc)) from exc
