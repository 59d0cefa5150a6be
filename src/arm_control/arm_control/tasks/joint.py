"""Joint-space tracking of a trajectory for every joint (the assignment's Q2)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from arm_control.state import ControlState, joint_names
from arm_control.tasks.base import Reference, Task
from arm_control.tasks.joint_rows import joint_rows
from arm_sim.robot_model import RobotModel
from arm_sim.world import Obstacles

__all__ = ["JointTask"]


class JointTask(Task):
    """``X = q``: ``J = I``, ``J-dot qd = 0``.  As the only level of a stack it gives
    the assignment's computed-torque law ``tau = A qdd_ref + b``."""

    name = "joint"
    summary = "joint trajectory tracking"
    default_kp, default_kd = 100.0, 20.0

    @classmethod
    def from_params(cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> JointTask:
        return cls(arm.n, cls.param(p, "kp"), cls.param(p, "kd"), arm.joint_names)

    def __init__(self, n: int, kp: float, kd: float, names: Sequence[str] | None = None) -> None:
        super().__init__(kp, kd)
        self.coordinates = tuple(names) if names else joint_names(n)  # the arm's joint names
        if len(self.coordinates) != n:
            raise ValueError(f"joint task: {len(self.coordinates)} names for {n} joints")
        self._eye = np.eye(n)
        self._eye.flags.writeable = False
        self._zero = np.zeros(n)

    def value(self, state: ControlState) -> np.ndarray:
        return state.q

    def jacobian(self, state: ControlState) -> np.ndarray:
        return self._eye

    def jacobian_dot_qdot(self, state: ControlState) -> np.ndarray:
        return self._zero

    def fill(self, state: ControlState, ref: Reference, out: np.ndarray) -> None:
        joint_rows(
            state.q, state.qd, ref.position, ref.velocity, ref.acceleration, self.kp, self.kd, out
        )
