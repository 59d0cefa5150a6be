"""The barrier rows of the joint limits (:mod:`arm_control.tasks.joint_limits`)."""

from __future__ import annotations

from arm_control.kernels.layout import ACC, ERR, JDQ, H
from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def joint_limit_rows(q, qd, lower, upper, margin, kp, kd, out):
    """The barrier rows of the joint limits (see :mod:`arm_control.tasks.joint_limits`):
    per joint i, first its lower limit (``d = q_i - lower_i``, ``J = e_i``), then its
    upper one (``d = upper_i - q_i``, ``J = -e_i``); each row the lower bound
    ``d-ddot >= -kd d-dot - kp (d - margin)`` (``J-dot qd = 0``), and ``margin - d``."""
    n = q.shape[0]
    for r in range(2 * n):
        for j in range(n):
            out[r, j] = 0.0
    for i in range(n):
        for side in range(2):
            r = 2 * i + side
            if side == 0:
                d = q[i] - lower[i]
                dd = qd[i]
                out[r, i] = 1.0
            else:
                d = upper[i] - q[i]
                dd = -qd[i]
                out[r, i] = -1.0
            out[r, n + JDQ] = 0.0
            out[r, n + ACC] = -kd * dd - kp * (d - margin)
            out[r, n + ERR] = margin - d
            out[r, n + H] = 0.0
