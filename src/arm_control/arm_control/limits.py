"""Actuator limits in the controller: the lowest-priority levels give way first.

With the stack's torque ``tau = b + sum_k tau_k`` (levels k = 1..K, highest
priority first) and per-joint limits ``|tau_j| <= L_j``, the controller scales
the levels from the bottom up: level K gets the largest ``s_K`` in [0, 1] that
keeps ``b + sum_{k<K} tau_k + s_K tau_K`` within the limits; if even ``s_K = 0``
is not enough it is dropped and level K - 1 is scaled the same way, and so
on.  A higher level is touched only when everything below it is gone.  If
``b`` alone is beyond a limit, the result is clipped (the actuator cannot do
more) and that is reported too.  Compiled (numpy and numba).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from arm_control import kernels

__all__ = ["Limited", "limit_torque"]


class Limited(NamedTuple):
    tau: np.ndarray  # (N,) within the limits
    scales: np.ndarray  # (K,) the factor each level's torque got (1: untouched, 0: dropped)
    clipped: bool  # b and the kept levels alone were beyond a limit: clipped


def limit_torque(b: np.ndarray, level_tau: np.ndarray, limits: np.ndarray) -> Limited:
    """``b + sum_k s_k tau_k`` within ``limits``, the lowest levels scaled first (see
    the module docstring; :func:`arm_control.kernels.limit_levels`).  ``level_tau`` is
    (K, N), highest priority first."""
    tau = np.empty(b.shape[0])
    scales = np.empty(level_tau.shape[0])
    clipped = kernels.limit_levels(b, level_tau, limits, tau, scales)
    return Limited(tau, scales, bool(clipped))
