"""Joint posture regulation, the lowest level of the assignment's Q4 and Q5 stacks."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from arm_control.tasks.base import Reference
from arm_control.tasks.joint import JointTask
from arm_msgs_py.paramspec import ParamError, ParamSpec
from arm_sim.robot_model import RobotModel
from arm_sim.world import Obstacles

__all__ = ["JointPostureTask"]


class JointPostureTask(JointTask):
    """``X = q`` driven to a fixed ``target`` [rad] (zeros in the assignment), ignoring setpoints:
    ``Xdd_ref = kp (q_target - q) - kd qd`` (the assignment's ``-K_pq q - K_dq qd``)."""

    name = "posture"
    summary = "joint posture"
    default_kp, default_kd = 25.0, 10.0

    @classmethod
    def extra_parameters(cls) -> tuple[ParamSpec, ...]:
        return (
            ParamSpec(
                f"tasks.{cls.name}.target",
                "double_array",
                [],
                "posture target per joint [rad]; [] = zeros",
                per_joint="each_or_none",
            ),
        )

    @classmethod
    def from_params(
        cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles
    ) -> JointPostureTask:
        return cls(arm.n, cls.param(p, "kp"), cls.param(p, "kd"), cls.param(p, "target"))

    def __init__(self, n: int, kp: float, kd: float, target=None) -> None:
        super().__init__(n, kp, kd)
        t = np.zeros(n) if target is None or len(target) == 0 else np.asarray(target, dtype=float)
        if t.shape != (n,) or not np.all(np.isfinite(t)):
            raise ParamError(
                f"tasks.posture.target: expected {n} finite angles [rad] (or []), got {target!r}"
            )
        self.target = t
        self.fixed_reference = Reference.at_rest(self.coordinates, t)
