"""The rows of an operational-space task (:mod:`arm_control.tasks.operational`)."""

from __future__ import annotations

from arm_control.kernels.layout import ACC, ERR, JDQ, H
from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def operational_rows(idx, X, Xd, J, Jdq, pos, vel, acc, kp, kd, out):
    """Rows ``idx`` of ``[theta, x, y]``: the model's J and J-dot qd rows, ``Xdd_ref =
    Xdd_des + kp (X_des - X) + kd (Xd_des - J qd)``."""
    n = J.shape[1]
    for r in range(idx.shape[0]):
        k = idx[r]
        for j in range(n):
            out[r, j] = J[k, j]
        e = pos[r] - X[k]
        out[r, n + JDQ] = Jdq[k]
        out[r, n + ACC] = acc[r] + kp * e + kd * (vel[r] - Xd[k])
        out[r, n + ERR] = e
        out[r, n + H] = 1.0
