"""Goals for the end effector: re-plan the running trajectory's x, y to a point.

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

from arm_control.trajectories import Trajectory
from arm_sim.world import Obstacles

__all__ = ["REACH_MARGIN", "GoalError", "plan_to_goal", "reach"]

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
    if not (math.isfinite(speed) and speed > 0.0):
        raise GoalError(f"goal_speed: must be > 0 [m/s], got {speed!r}")
    now = current.sample(t)
    start = now.position.copy()
    end = start.copy()
    ix, iy = coords.index("x"), coords.index("y")
    end[ix], end[iy] = gx, gy
    dist = math.hypot(gx - start[ix], gy - start[iy])
    duration = max(MIN_DURATION, 1.5 * dist / speed)
    return Trajectory(
        coords,
        [t, t + duration],
        [start, end],
        [now.velocity, np.zeros_like(start)],
        "cubic",
    )
