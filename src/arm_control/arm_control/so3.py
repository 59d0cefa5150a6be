"""Rotations as rotation vectors (numpy only): ``exp`` and ``log`` of SO(3), and the
orientation error a task drives to zero.

A rotation vector ``r`` is the axis times the angle (``|r| <= pi``).  The error between a
desired and a current orientation is ``log(R_des R^T)`` in world axes: the rotation that
takes the current frame to the desired one, whose rate is ``omega_des - omega`` (world
angular velocities) for small errors.  Differences of rotation vectors are never errors.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["exp", "log", "orientation_error"]


def _hat(r: np.ndarray) -> np.ndarray:
    x, y, z = r
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def exp(r) -> np.ndarray:
    """The rotation matrix of the rotation vector ``r`` (Rodrigues)."""
    r = np.asarray(r, dtype=float)
    theta = math.sqrt(float(r @ r))
    K = _hat(r)
    if theta < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + math.sin(theta) / theta * K + (1.0 - math.cos(theta)) / theta**2 * K @ K


def log(R) -> np.ndarray:
    """The rotation vector of the rotation matrix ``R`` (angle in [0, pi])."""
    R = np.asarray(R, dtype=float)
    c = 0.5 * (float(np.trace(R)) - 1.0)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # 2 sin(theta) a
    theta = math.atan2(0.5 * math.sqrt(float(w @ w)), c)  # accurate at 0 and at pi alike
    if theta < 1e-8:
        return 0.5 * w
    if math.pi - theta > 1e-6:
        return theta / (2.0 * math.sin(theta)) * w
    # near pi: the axis from the symmetric part, its sign from w
    c = math.cos(theta)
    B = 0.5 * (R + R.T) - c * np.eye(3)  # = (1 - c) a a^T
    k = int(np.argmax(np.diag(B)))
    axis = B[:, k] / math.sqrt(max(B[k, k], 1e-300))
    if float(axis @ w) < 0.0:
        axis = -axis
    return theta * axis / np.linalg.norm(axis)


def orientation_error(r_des, r) -> np.ndarray:
    """``log(exp(r_des) exp(r)^T)``: the world-axes rotation from ``r`` to ``r_des``."""
    return log(exp(r_des) @ exp(r).T)
