"""The rows of a joint-space task (:mod:`arm_control.tasks.joint`)."""

from __future__ import annotations

from arm_control.kernels.layout import ACC, ERR, JDQ, H
from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def joint_rows(q, qd, pos, vel, acc, kp, kd, out):
    """``X = q``: ``J = I``, ``J-dot qd = 0``, ``Xdd_ref = qdd_des + kp (q_des - q) +
    kd (qd_des - qd)``."""
    n = q.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
        out[i, i] = 1.0
        e = pos[i] - q[i]
        out[i, n + JDQ] = 0.0
        out[i, n + ACC] = acc[i] + kp * e + kd * (vel[i] - qd[i])
        out[i, n + ERR] = e
        out[i, n + H] = 1.0
