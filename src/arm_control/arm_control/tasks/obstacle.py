"""Obstacle avoidance for the whole arm: a barrier on every distance to an obstacle.

Obstacles are the world's (:mod:`arm_sim.world`): line segments ``p1 -> p2``
in the plane with the safety distance ``beta``.  The task has one row per pair
of a body and an obstacle segment: first the end effector against each segment
(the assignment's Q5 task), then, with ``whole_arm``, each link (the segment from
joint k to joint k + 1) against each segment, at their closest pair of points.
For a pair at distance ``d`` along the unit normal ``n`` from the obstacle
point to the arm point:

* ``J_d = n^T J_p`` (1, N), with ``J_p`` the Jacobian of the arm point as a
  point fixed on its link.  (The assignment's ``J_obs = R^-1 S R J_p`` has rank one,
  so its ``(J_obs A^-1 J_obs^T)^-1`` does not exist; ``J_d`` spans the same row
  space.)
* ``J-dot qd`` of ``d``: ``n^T (J_p-dot qd)``; plus ``|pd_perp|^2 / d`` when
  both closest points are end points (``n`` turns with the velocity across
  it); or, when the closest arm point slides along link k past an obstacle end
  point, ``- 2 sigma w_k (u_k . v_k) - w_k^2 d`` (``u_k`` along the link,
  ``sigma = n . u_k_perp``, ``w_k`` its absolute angular velocity, ``v_k`` the
  velocity of joint k).  Each is checked against finite differences.

The barrier (a second-order control barrier function on ``h = d - d_b``, with
``d_b = beta + margin``): each row is the inequality

    d-ddot >= -kd d-dot - kp (d - d_b)

With ``kd^2 >= 4 kp`` the polynomial ``s^2 + kd s + kp`` has real roots
``-g1 <= -g2 < 0``; whenever ``d-dot >= -g1 (d - d_b)`` holds once with
``d >= d_b`` (an arm at rest outside ``d_b`` qualifies), every later state has
``d >= d_b``: the row never lets the distance fall faster than an overdamped
spring would, whatever the speed of the approach.  It acts only when the rest
of the stack would break it (the stack's active set), so away from the
obstacles and when moving away the other tasks are untouched, and it engages
earlier the faster the arm comes: at a steady approach speed ``v`` it bites at
``d - d_b = kd v / kp`` and then asks a deceleration that peaks at ``c v``, a
constant of the gains (``c = 5 /s`` for kp 200, kd 30; ``g / e`` for a double
root ``g``).

The guarantee holds while the actuators can deliver what the rows ask (the
controller's ``torque_limits`` cut the lowest levels first and the barrier
last): the deceleration ``c v`` along ``n`` must be within what the limits
allow there, or equivalently the arm must be able to stop from ``v`` within
``kd v / kp``.  ``margin`` covers what the model does not know: an unmodelled
disturbance of up to ``kp margin`` [m/s^2] along ``n`` (the plant's friction,
the torque held between ticks) still keeps ``d >= beta``.

The assignment's law ``dd_ref = 2 kp (d* - d) - kd d-dot`` (a spring towards
``d*``, with ``V = (d - d*)^2``) is this bound used as an equality inside
``d*``: it pulls the arm back to ``d*`` even when it is moving away, and at
speed it is overrun (its activation ignores the approach velocity).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from arm_control.state import ControlState
from arm_control.tasks.base import BarrierTask, CompiledBarrierTask, Reference, barrier_rates
from arm_control.tasks.obstacle_rows import obstacle_rows
from arm_msgs_py.names import OPERATIONAL
from arm_msgs_py.paramspec import ParamError, ParamSpec
from arm_sim.robot_model import RobotModel
from arm_sim.world import Obstacles

__all__ = ["ObstacleAvoidanceTask", "barrier_rates"]  # barrier_rates: from base, as before


class ObstacleAvoidanceTask(CompiledBarrierTask):
    """Barrier rows: the end effector, then every link, against every obstacle segment."""

    name = "obstacle"
    summary = "obstacle barrier"
    default_kp, default_kd = 100.0, 20.0
    needs_obstacles = True
    default_margin = 0.02
    margin_help = (
        "the barrier stands at safety_distance + margin; the margin absorbs an "
        "unmodelled disturbance of up to kp * margin [m/s^2] [m]"
    )

    @classmethod
    def extra_parameters(cls) -> tuple[ParamSpec, ...]:
        return (
            cls.margin_parameter(),
            ParamSpec(
                f"tasks.{cls.name}.whole_arm",
                "bool",
                True,
                "keep every link off the obstacles (false: only the end effector)",
            ),
        )

    @classmethod
    def available(cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> bool:
        return len(world) > 0

    @classmethod
    def from_params(cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> BarrierTask:
        if tuple(arm.coordinates) != OPERATIONAL:  # a spatial arm: capsules among solids
            from arm_control.tasks.spatial_obstacle import SpatialObstacleTask

            return SpatialObstacleTask(
                cls.param(p, "kp"), cls.param(p, "kd"), world, arm, cls.param(p, "margin"),
                cls.param(p, "whole_arm"),
            )  # fmt: skip
        world.check_arm(False, "the planar arm")
        return cls(
            cls.param(p, "kp"),
            cls.param(p, "kd"),
            world,
            arm.n,
            cls.param(p, "margin"),
            cls.param(p, "whole_arm"),
        )

    def __init__(
        self,
        kp: float,
        kd: float,
        world: Obstacles,
        n: int = 3,
        margin: float = default_margin,
        whole_arm: bool = True,
    ) -> None:
        super().__init__(kp, kd)
        if len(world) == 0:
            raise ParamError(
                "task_stack: the obstacle task needs obstacles: set obstacles.segments "
                "(x1 y1 x2 y2 per segment) under /**"
            )
        margin = float(margin)
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ParamError(f"tasks.obstacle.margin: must be finite and >= 0 [m], got {margin!r}")
        segs = world.segments
        self.segments = np.ascontiguousarray(segs, dtype=float)
        self.safety_distance = world.safety_distance
        self.margin = margin
        self.barrier_distance = world.safety_distance + margin  # d_b
        self.infinite_lines = bool(world.infinite_lines)
        self.whole_arm = bool(whole_arm)
        self.n = int(n)
        names = [f"obstacle{i + 1}" for i in range(len(segs))]
        if self.whole_arm:
            names += [
                f"link{k + 1}_obstacle{i + 1}" for k in range(self.n) for i in range(len(segs))
            ]
        self.coordinates = tuple(names)
        self.fixed_reference = Reference.at_rest(
            self.coordinates, np.full(len(names), self.barrier_distance)
        )

    def fill(self, state: ControlState, ref: Reference, out: np.ndarray) -> None:
        """Distances, normal Jacobians, drifts and the least accelerations of every pair
        (:func:`arm_control.tasks.obstacle_rows.obstacle_rows`; formulas in the module docstring)."""
        obstacle_rows(
            self.segments, self.infinite_lines, self.whole_arm, self.barrier_distance,
            state.terms.joint_positions, state.qd, self.kp, self.kd, out,
        )  # fmt: skip
