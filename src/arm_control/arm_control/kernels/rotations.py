"""Rotations as rotation vectors, compiled: SO(3)'s ``exp`` and ``log`` and the orientation
error (:mod:`arm_control.so3` is their interface; the formulas are there)."""

from __future__ import annotations

import math

import numpy as np

from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def exp_into(r, R):
    """The rotation matrix of the rotation vector ``r`` into ``R`` (3, 3) (Rodrigues; its
    series below 1e-8 rad)."""
    x, y, z = r[0], r[1], r[2]
    theta2 = x * x + y * y + z * z
    theta = math.sqrt(theta2)
    if theta < 1e-8:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta2
    # I + a K + b K^2, K = hat(r), K^2 = r r^T - |r|^2 I
    R[0, 0] = 1.0 + b * (x * x - theta2)
    R[1, 1] = 1.0 + b * (y * y - theta2)
    R[2, 2] = 1.0 + b * (z * z - theta2)
    R[0, 1] = -a * z + b * x * y
    R[1, 0] = a * z + b * x * y
    R[0, 2] = a * y + b * x * z
    R[2, 0] = -a * y + b * x * z
    R[1, 2] = -a * x + b * y * z
    R[2, 1] = a * x + b * y * z


@njit
def log_into(R, out):
    """The rotation vector of ``R`` into ``out`` (3,): the angle in [0, pi], accurate at
    0 and at pi alike (near pi the axis from the symmetric part, its sign from the skew)."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    wx = R[2, 1] - R[1, 2]
    wy = R[0, 2] - R[2, 0]
    wz = R[1, 0] - R[0, 1]
    s = 0.5 * math.sqrt(wx * wx + wy * wy + wz * wz)
    theta = math.atan2(s, c)
    if theta < 1e-8:
        out[0], out[1], out[2] = 0.5 * wx, 0.5 * wy, 0.5 * wz
        return
    if math.pi - theta > 1e-6:
        k = theta / (2.0 * math.sin(theta))
        out[0], out[1], out[2] = k * wx, k * wy, k * wz
        return
    cc = math.cos(theta)
    best = 0
    for i in range(3):
        if R[i, i] > R[best, best]:
            best = i
    bkk = R[best, best] - cc
    norm = math.sqrt(max(bkk, 1e-300))
    ax = (0.5 * (R[0, best] + R[best, 0]) - (cc if best == 0 else 0.0)) / norm
    ay = (0.5 * (R[1, best] + R[best, 1]) - (cc if best == 1 else 0.0)) / norm
    az = (0.5 * (R[2, best] + R[best, 2]) - (cc if best == 2 else 0.0)) / norm
    if ax * wx + ay * wy + az * wz < 0.0:
        ax, ay, az = -ax, -ay, -az
    n = math.sqrt(ax * ax + ay * ay + az * az)
    out[0], out[1], out[2] = theta * ax / n, theta * ay / n, theta * az / n


@njit
def orientation_error_into(r_des, r, out):
    """``log(exp(r_des) exp(r)^T)`` into ``out`` (3,)."""
    A = np.empty((3, 3))
    B = np.empty((3, 3))
    exp_into(r_des, A)
    exp_into(r, B)
    C = A @ B.T
    log_into(C, out)
