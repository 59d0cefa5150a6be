"""Rotations as rotation vectors (numpy only): ``exp`` and ``log`` of SO(3), and the
orientation error a task drives to zero.

A rotation vector ``r`` is the axis times the angle (``|r| <= pi``).  The error between a
desired and a current orientation is ``log(R_des R^T)`` in world axes: the rotation that
takes the current frame to the desired one, whose rate is ``omega_des - omega`` (world
angular velocities) for small errors.  Differences of rotation vectors are never errors.
"""

from __future__ import annotations

import numpy as np

from arm_control.kernels.rotations import exp_into, log_into, orientation_error_into

__all__ = ["exp", "log", "orientation_error"]


def exp(r) -> np.ndarray:
    """The rotation matrix of the rotation vector ``r`` (Rodrigues:
    ``I + sin(t)/t K + (1 - cos t)/t^2 K^2``, ``K = hat(r)``, ``t = |r|``)."""
    R = np.empty((3, 3))
    exp_into(np.asarray(r, dtype=float).reshape(3), R)
    return R


def log(R) -> np.ndarray:
    """The rotation vector of the rotation matrix ``R`` (angle in [0, pi]; near pi the
    axis from the symmetric part ``(R + R^T)/2 - cos(t) I = (1 - cos t) a a^T``, its sign
    from the skew part)."""
    out = np.empty(3)
    log_into(np.ascontiguousarray(R, dtype=float).reshape(3, 3), out)
    return out


def orientation_error(r_des, r, out: np.ndarray | None = None) -> np.ndarray:
    """``log(exp(r_des) exp(r)^T)``: the world-axes rotation from ``r`` to ``r_des``."""
    out = np.empty(3) if out is None else out
    orientation_error_into(
        np.asarray(r_des, dtype=float).reshape(3), np.asarray(r, dtype=float).reshape(3), out
    )
    return out
