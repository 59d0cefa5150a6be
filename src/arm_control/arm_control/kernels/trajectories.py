"""Sampling a piecewise polynomial (Horner's rule and its first two derivatives)."""

from __future__ import annotations

import numpy as np

from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def sample_piecewise(times, coeffs, first, last, t, pos, vel, acc):
    """Position, velocity and acceleration at ``t`` of a piecewise polynomial:
    segment i spans ``times[i]..times[i+1]`` with ``coeffs[i] (deg+1, m)``, highest
    power first, in local time ``s = t - times[i]`` (Horner's rule with its first
    two derivatives).  Before the first time it holds ``first``, after the last
    ``last``, at rest."""
    m = pos.shape[0]
    K = times.shape[0]
    if t <= times[0] or t >= times[K - 1]:
        hold = first if t <= times[0] else last
        for j in range(m):
            pos[j] = hold[j]
            vel[j] = 0.0
            acc[j] = 0.0
        return
    i = np.searchsorted(times, t, side="right") - 1
    s = t - times[i]
    for j in range(m):
        p = coeffs[i, 0, j]
        dp = 0.0
        ddp = 0.0
        for k in range(1, coeffs.shape[1]):
            ddp = ddp * s + 2.0 * dp
            dp = dp * s + p
            p = p * s + coeffs[i, k, j]
        pos[j] = p
        vel[j] = dp
        acc[j] = ddp
