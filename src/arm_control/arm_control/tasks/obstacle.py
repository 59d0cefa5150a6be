"""Obstacle avoidance for the end effector (the seed's Q5, with its math corrected).

Obstacles are the world's (:mod:`arm_sim.world`): line segments ``p1 -> p2``
in the plane.  For the end effector ``p`` the closest obstacle point is
``p_proj = p1 + clamp(a.b / a.a, 0, 1) a`` with ``a = p2 - p1``, ``b = p - p1``
(the seed's ``p1 + a a^T b / a^T a``, clamped; :func:`arm_sim.world.closest_point`).
The task coordinate of each obstacle is the distance ``d = ||p - p_proj||``
along the unit normal ``n = (p - p_proj) / d``.

Corrections to the seed (see DESIGN.md):

* ``J_obs = R^-1 S R J_p`` has rank one, so ``(J_obs A^-1 J_obs^T)^-1`` does
  not exist.  This task uses the one-row normal-direction Jacobian
  ``J_d = n^T J_p`` (1, N) per obstacle, which spans the same row space.
* ``J-dot qd`` of ``d``: ``n^T (J_p-dot qd)`` plus, where the closest point is
  a segment end (so ``n`` turns), ``|pd_perp|^2 / d`` with ``pd_perp`` the
  velocity across the normal.
* With ``V = (d - d*)^2`` the gradient along the normal is ``2 (d - d*)`` (the
  seed writes ``|| d_obs - beta ||``), and the damping opposes velocity:
  ``dd_ref = -kp dV/dd - kd d-dot = 2 kp (d* - d) - kd d-dot``.

Safety: the end effector must stay outside ``beta`` (the safety distance).  The
task is active inside the activation distance ``d* = beta + margin`` and
pushes back towards ``d*``; its activation rises smoothly (C1 smoothstep) from
0 at ``d*`` to 1 at ``beta + margin / 2``, so switching it on and off never
makes the torque jump, and it holds strict priority well before ``beta``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from arm_control import kernels
from arm_control.kernels import smoothstep
from arm_control.state import ControlState
from arm_control.tasks.base import Reference, Task
from arm_msgs_py.paramspec import ParamError, ParamSpec
from arm_sim.world import Obstacles

__all__ = ["ObstacleAvoidanceTask", "smoothstep"]


class ObstacleAvoidanceTask(Task):
    """One row per obstacle segment: the end effector's distance to it (see module doc)."""

    name = "obstacle"
    summary = "obstacle repulsion"
    default_kp, default_kd = 200.0, 30.0
    tracking_error = False
    needs_obstacles = True

    @classmethod
    def extra_parameters(cls) -> tuple[ParamSpec, ...]:
        return (
            ParamSpec(
                f"tasks.{cls.name}.activation_margin",
                "double",
                0.1,
                "the repulsion acts within safety_distance + margin and is fully on at half the "
                "margin [m]",
                low=1e-4,
                high=10.0,
            ),
        )

    @classmethod
    def from_params(cls, p: Mapping[str, Any], n: int, world: Obstacles) -> ObstacleAvoidanceTask:
        return cls(cls.param(p, "kp"), cls.param(p, "kd"), world, cls.param(p, "activation_margin"))

    def __init__(
        self, kp: float, kd: float, world: Obstacles, activation_margin: float = 0.1
    ) -> None:
        super().__init__(kp, kd)
        if len(world) == 0:
            raise ParamError(
                "task_stack: the obstacle task needs obstacles: set obstacles.segments "
                "(x1 y1 x2 y2 per segment) under /**"
            )
        segs = world.segments
        beta = world.safety_distance
        margin = float(activation_margin)
        if not (math.isfinite(margin) and margin > 0.0):
            raise ParamError(
                f"tasks.obstacle.activation_margin: must be finite and > 0 [m], got {activation_margin!r}"
            )
        self.segments = np.ascontiguousarray(segs, dtype=float)
        self.safety_distance = beta
        self.activation_margin = margin
        self.activation_distance = beta + margin  # d*
        self.infinite_lines = bool(world.infinite_lines)
        self.coordinates = tuple(f"obstacle{i + 1}" for i in range(len(segs)))
        self.fixed_reference = Reference.at_rest(
            self.coordinates, np.full(len(segs), self.activation_distance)
        )

    def fill(self, state: ControlState, ref: Reference, out: np.ndarray) -> None:
        """Distances, normal Jacobians, drifts, activations and ``dd_ref`` in one pass
        (:func:`arm_control.kernels.obstacle_rows`; formulas in the module docstring)."""
        t = state.terms
        kernels.obstacle_rows(
            self.segments, self.infinite_lines, self.safety_distance, self.activation_margin,
            t.X, t.Xd, t.J, t.Jdot_qd, state.qd, ref.position, self.kp, self.kd, out,
        )  # fmt: skip

    def value(self, state: ControlState) -> np.ndarray:
        ref = self.fixed_reference
        return ref.position - self.evaluate(state, ref).error

    def jacobian(self, state: ControlState) -> np.ndarray:
        return self.evaluate(state, self.fixed_reference).J

    def jacobian_dot_qdot(self, state: ControlState) -> np.ndarray:
        return self.evaluate(state, self.fixed_reference).Jdot_qd

    def activation(self, state: ControlState) -> np.ndarray:
        return self.evaluate(state, self.fixed_reference).activation

    def acceleration_reference(
        self, state: ControlState, ref: Reference, J: np.ndarray
    ) -> np.ndarray:
        """``dd_ref = 2 kp (d* - d) - kd d-dot`` (the corrected seed law, see module doc)."""
        return self.evaluate(state, ref).acceleration
