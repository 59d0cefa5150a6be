"""Goals for the end effector: re-plan the running trajectory's x, y (a planar arm's) or
x, y, z (a spatial arm's hand, its orientation held: :func:`plan_to_point`) to a point.

A goal (from Foxglove's 3D panel, on ``/arm/goal``) replaces what the trajectory
does after a time ``t`` (the trajectory node's last published setpoint): from
the trajectory's own position and velocity at ``t`` (so the setpoints stay
continuous), a cubic to the goal at rest.  Its
duration makes the cubic's peak speed ``1.5 d / T`` equal ``goal_speed`` for the
distance ``d``.  Other coordinates of the trajectory (theta, say) come to rest
where they are over the same time.

A goal is rejected, with the reason, and nothing changes, when the trajectory
does not drive x and y, when it is out of the arm's reach (the annulus
``max(0, l_max - (sum l - l_max)) <= |p| <= sum l``, less a small margin that
keeps the arm off the stretched singularity), or when it lies inside an
obstacle's safety band.  Pure numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from arm_control.rotation_path import ROTATION
from arm_control.trajectories import Trajectory
from arm_sim.world import Obstacles

__all__ = ["REACH_MARGIN", "GoalError", "plan_to_goal", "plan_to_point", "reach"]

REACH_MARGIN = 0.02  # [m] a goal this close to the reach's edge is refused (singular there)
MIN_DURATION = 0.2  # [s] the shortest re-planned motion


class GoalError(ValueError):
    """A goal that cannot be taken, with the reason."""


def reach(link_lengths: Sequence[float]) -> tuple[float, float]:
    """The radii ``(r_min, r_max)`` of the annulus a planar chain reaches [m]."""
    lengths = np.asarray(link_lengths, dtype=float)
    longest = float(lengths.max())
    return max(0.0, longest - (float(lengths.sum()) - longest)), float(lengths.sum())


def plan_to_goal(
    current: Trajectory,
    t: float,
    goal: Sequence[float],
    speed: float,
    link_lengths: Sequence[float],
    world: Obstacles,
) -> Trajectory:
    """The trajectory that leaves ``current`` at ``t`` and goes to ``goal``
    (x, y [m]) at ``speed`` [m/s] (see the module docstring); GoalError if it cannot."""
    coords = current.coordinates
    if "x" not in coords or "y" not in coords:
        raise GoalError(
            f"the trajectory drives {list(coords)}: a goal needs x and y among its coordinates"
        )
    gx, gy = (float(v) for v in goal)
    if not (math.isfinite(gx) and math.isfinite(gy)):
        raise GoalError(f"goal ({gx}, {gy}): must be finite")
    r = math.hypot(gx, gy)
    r_min, r_max = reach(link_lengths)
    if r > r_max - REACH_MARGIN or r < r_min + REACH_MARGIN:
        raise GoalError(
            f"goal ({gx:.3f}, {gy:.3f}) m is out of reach: {r:.3f} m from the base, the arm "
            f"reaches {r_min + REACH_MARGIN:.3f} to {r_max - REACH_MARGIN:.3f} m"
        )
    if len(world):
        d = float(world.distances(np.array([[gx, gy]])).min())
        if d < world.safety_distance:
            raise GoalError(
                f"goal ({gx:.3f}, {gy:.3f}) m is inside an obstacle's safety band: {d:.3f} m "
                f"from it, the safety distance is {world.safety_distance:g} m"
            )
    return _replan(current, t, {"x": gx, "y": gy}, speed)


def plan_to_point(
    current: Trajectory,
    t: float,
    goal: Sequence[float],
    speed: float,
    reach_sphere: tuple[Sequence[float], float],
    world: Obstacles,
) -> Trajectory:
    """A spatial arm's goal: the trajectory that leaves ``current`` at ``t`` and takes the
    hand's origin to ``goal`` (x, y, z [m]) at ``speed`` [m/s], its orientation held as
    it is at ``t`` (a turning hand stops turning); GoalError if the trajectory does not
    drive x, y and z, or the point is beyond ``reach_sphere`` (centre, radius [m]), or
    within the safety distance of an obstacle (the table top included)."""
    coords = current.coordinates
    if not {"x", "y", "z"} <= set(coords):
        raise GoalError(
            f"the trajectory drives {list(coords)}: a goal needs x, y and z among its coordinates"
        )
    p = np.array([float(v) for v in goal])
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise GoalError(f"goal {p.tolist()}: must be three finite numbers")
    where = f"goal ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m"
    centre, radius = np.asarray(reach_sphere[0], dtype=float), float(reach_sphere[1])
    r = float(np.linalg.norm(p - centre))
    if r > radius - REACH_MARGIN:
        raise GoalError(
            f"{where} is out of reach: {r:.3f} m from the shoulder, the arm reaches at most "
            f"{radius - REACH_MARGIN:.3f} m"
        )
    if world.solids:
        d = world.capsule_distances(p[None, None], p[None, None], [0.0])[0, 0]
        k = int(np.argmin(d))
        if d[k] < world.safety_distance:
            raise GoalError(
                f"{where} is within the safety distance of {world.solid_names()[k]}: "
                f"{d[k]:.3f} m from it, the safety distance is {world.safety_distance:g} m"
            )
    return _replan(current, t, dict(zip("xyz", p.tolist())), speed)


def _replan(current: Trajectory, t: float, targets: dict, speed: float) -> Trajectory:
    """From ``current``'s position and velocity at ``t``, a cubic to ``targets`` (the
    coordinates named, at rest) at ``speed``; the others come to rest where they are."""
    if not (math.isfinite(speed) and speed > 0.0):
        raise GoalError(f"goal_speed: must be > 0 [m/s], got {speed!r}")
    coords = current.coordinates
    now = current.sample(t)
    start = now.position.copy()
    end = start.copy()
    for c, v in targets.items():
        end[coords.index(c)] = v
    moved = [coords.index(c) for c in targets]
    dist = float(np.linalg.norm(end[moved] - start[moved]))
    duration = max(MIN_DURATION, 1.5 * dist / speed)
    velocity = now.velocity.copy()
    velocity[[coords.index(c) for c in ROTATION if c in coords]] = 0.0  # held: at rest
    return Trajectory(
        coords,
        [t, t + duration],
        [start, end],
        [velocity, np.zeros_like(start)],
        "cubic",
    )
