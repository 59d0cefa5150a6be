"""The rows of an operational-space task (:mod:`arm_control.tasks.operational`)."""

from __future__ import annotations

import numpy as np

from arm_control.kernels.layout import ACC, ERR, JDQ, H
from arm_control.kernels.rotations import orientation_error_into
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


@njit
def frame_rows(idx, rot, frame_rot, X, Xd, J, Jdq, pos, vel, acc, kp, kd, out):
    """The rows of a spatial arm's frame task: as :func:`operational_rows`, except that
    the orientation's three rows (at ``rot`` among the task's rows, ``frame_rot`` among
    the frame's coordinates; ``rot[0] < 0``: none) take the error on SO(3),
    ``log(exp(r_des) exp(r)^T)``, never a difference of rotation vectors."""
    operational_rows(idx, X, Xd, J, Jdq, pos, vel, acc, kp, kd, out)
    if rot[0] < 0:
        return
    n = J.shape[1]
    r_des = np.empty(3)
    r_now = np.empty(3)
    e = np.empty(3)
    for i in range(3):
        r_des[i] = pos[rot[i]]
        r_now[i] = X[frame_rot[i]]
    orientation_error_into(r_des, r_now, e)
    for i in range(3):
        r = rot[i]
        k = idx[r]
        out[r, n + ACC] = acc[r] + kp * e[i] + kd * (vel[r] - Xd[k])
        out[r, n + ERR] = e[i]
