"""Joint posture regulation, the lowest level of the seed's Q4 and Q5 stacks."""

from __future__ import annotations

import numpy as np

from arm_control.errors import ConfigError
from arm_control.tasks.base import Reference
from arm_control.tasks.joint import JointTask

__all__ = ["JointPostureTask"]


class JointPostureTask(JointTask):
    """``X = q`` driven to a fixed ``target`` [rad] (zeros in the seed), ignoring setpoints:
    ``Xdd_ref = kp (q_target - q) - kd qd`` (the seed's ``-K_pq q - K_dq qd``)."""

    name = "posture"

    def __init__(self, n: int, kp: float, kd: float, target=None) -> None:
        super().__init__(n, kp, kd)
        t = np.zeros(n) if target is None or len(target) == 0 else np.asarray(target, dtype=float)
        if t.shape != (n,) or not np.all(np.isfinite(t)):
            raise ConfigError(
                f"tasks.posture.target: expected {n} finite angles [rad] (or []), got {target!r}"
            )
        self.target = t
        self.fixed_reference = Reference(t, np.zeros(n), np.zeros(n))
