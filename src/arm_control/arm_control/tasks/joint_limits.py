"""The joint limits as a barrier: every joint stays inside its limits, at any speed the
actuators can stop from.

With the arm's ``arm.joint_lower_limits`` and ``arm.joint_upper_limits``, the task
has two rows per joint: ``d = q_i - lower_i`` and ``d = upper_i - q_i``, each the
inequality (a second-order control barrier function, as the obstacle barrier)

    d-ddot >= -kd d-dot - kp (d - margin)

with ``kd^2 >= 4 kp`` (an overdamped bound): once a joint is at least ``margin``
inside its limit and not closing faster than ``g1 (d - margin)``, it stays
``margin`` inside.  ``J`` is ``+e_i`` or ``-e_i`` and ``J-dot qd = 0``.  The
stack's active-set search keeps only the rows the rest of the stack would
break, so away from the limits the other tasks are untouched.  "Tasks are
soft, limits are hard": put it at the top of the stack.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from arm_control.state import ControlState
from arm_control.tasks.base import BarrierTask, Reference
from arm_control.tasks.joint_limit_rows import joint_limit_rows
from arm_msgs_py.names import joint_names
from arm_msgs_py.paramspec import ParamError, ParamSpec
from arm_sim.arm_params import joint_limits
from arm_sim.robot_model import RobotModel
from arm_sim.world import Obstacles

__all__ = ["JointLimitTask"]


class JointLimitTask(BarrierTask):
    """Barrier rows: each joint against its lower and its upper limit."""

    name = "joint_limits"
    summary = "joint-limit barrier"
    default_kp, default_kd = 100.0, 20.0
    default_margin = 0.05
    margin_help = "the barrier stands this far inside each limit [rad]"
    margin_high = 1.0

    @classmethod
    def extra_parameters(cls) -> tuple[ParamSpec, ...]:
        return (cls.margin_parameter(),)

    @classmethod
    def available(cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> bool:
        return joint_limits(p, arm.n) is not None

    @classmethod
    def from_params(cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> JointLimitTask:
        limits = joint_limits(p, arm.n)
        if limits is None:
            raise ParamError(
                "task_stack: the joint_limits task needs joint limits: set "
                "arm.joint_lower_limits and arm.joint_upper_limits (one per joint) where the "
                "arm is declared"
            )
        return cls(cls.param(p, "kp"), cls.param(p, "kd"), *limits, cls.param(p, "margin"))

    def __init__(self, kp: float, kd: float, lower, upper, margin: float = default_margin) -> None:
        super().__init__(kp, kd)
        self.lower = np.ascontiguousarray(lower, dtype=float)
        self.upper = np.ascontiguousarray(upper, dtype=float)
        margin = float(margin)
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ParamError(f"tasks.joint_limits.margin: must be finite and >= 0, got {margin!r}")
        if np.any(self.upper - self.lower <= 2.0 * margin):
            raise ParamError(
                "tasks.joint_limits.margin: every joint's range must be wider than twice the "
                f"margin ({margin} rad)"
            )
        self.margin = margin
        names = joint_names(self.lower.size)
        self.coordinates = tuple(f"{j}_{side}" for j in names for side in ("lower", "upper"))
        self.fixed_reference = Reference.at_rest(
            self.coordinates, np.full(len(self.coordinates), margin)
        )

    def fill(self, state: ControlState, ref: Reference, out: np.ndarray) -> None:
        joint_limit_rows(
            state.q, state.qd, self.lower, self.upper, self.margin, self.kp, self.kd, out
        )

    def value(self, state: ControlState) -> np.ndarray:
        """The distance of each joint to each of its limits [rad]."""
        d = np.empty(2 * self.lower.size)
        d[0::2] = state.q - self.lower
        d[1::2] = self.upper - state.q
        return d

    def jacobian(self, state: ControlState) -> np.ndarray:
        n = self.lower.size
        J = np.zeros((2 * n, n))
        J[0::2] = np.eye(n)
        J[1::2] = -np.eye(n)
        return J

    def jacobian_dot_qdot(self, state: ControlState) -> np.ndarray:
        return np.zeros(2 * self.lower.size)

    def acceleration_reference(
        self, state: ControlState, ref: Reference, J: np.ndarray
    ) -> np.ndarray:
        """The least ``d-ddot`` each row allows: ``-kd d-dot - kp (d - margin)``."""
        return -self.kd * (J @ state.qd) - self.kp * (self.value(state) - self.margin)
