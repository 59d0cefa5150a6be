"""Actuator limits in the controller: the lowest-priority levels give way first.

With the stack's torque ``tau = b + sum_k tau_k`` (levels k = 1..K, highest
priority first) and per-joint limits ``|tau_j| <= L_j``, the controller scales
the levels from the bottom up: level K gets the largest ``s_K`` in [0, 1] that
keeps ``b + sum_{k<K} tau_k + s_K tau_K`` within the limits; if even ``s_K = 0``
is not enough it is dropped and level K - 1 is scaled the same way, and so
on.  A higher level is touched only when everything below it is gone.  If
``b`` alone is beyond a limit, the result is clipped (the actuator cannot do
more) and that is reported too.  Pure numpy.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Limited", "limit_torque"]


class Limited(NamedTuple):
    tau: np.ndarray  # (N,) within the limits
    scales: np.ndarray  # (K,) the factor each level's torque got (1: untouched, 0: dropped)
    clipped: bool  # b and the kept levels alone were beyond a limit: clipped


def _largest_scale(base: np.ndarray, d: np.ndarray, limits: np.ndarray) -> float | None:
    """The largest s in [0, 1] with |base + s d| <= limits per joint, None if none."""
    lo, hi = 0.0, 1.0
    for c, dj, lim in zip(base.tolist(), d.tolist(), limits.tolist()):
        if dj == 0.0:
            if abs(c) > lim:
                return None
            continue
        a, b = (-lim - c) / dj, (lim - c) / dj
        if a > b:
            a, b = b, a
        lo, hi = max(lo, a), min(hi, b)
        if lo > hi:
            return None
    return hi


def limit_torque(b: np.ndarray, level_tau: np.ndarray, limits: np.ndarray) -> Limited:
    """``b + sum_k s_k tau_k`` within ``limits``, the lowest levels scaled first (see
    the module docstring).  ``level_tau`` is (K, N), highest priority first."""
    K = level_tau.shape[0]
    scales = np.ones(K)
    total = b + level_tau.sum(axis=0)
    if np.all(np.abs(total) <= limits):
        return Limited(total, scales, False)
    for k in range(K - 1, -1, -1):
        base = b + level_tau[:k].sum(axis=0)
        s = _largest_scale(base, level_tau[k], limits)
        if s is not None:
            scales[k] = s
            # the clip only removes rounding: s puts every joint within its limit
            return Limited(np.clip(base + s * level_tau[k], -limits, limits), scales, False)
        scales[k] = 0.0
    return Limited(np.clip(b, -limits, limits), scales, True)
