"""The torque limits over the stack's levels: the lowest levels scaled first."""

from __future__ import annotations

from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def limit_levels(b, level_tau, limits, tau, scales):
    """``tau = b + sum_k s_k tau_k`` within ``|tau_j| <= limits_j``, the lowest levels
    scaled first (see :mod:`arm_control.limits`): fills ``tau (N,)`` and ``scales (K,)``
    and returns True if even ``b`` and the kept levels were beyond a limit (then ``tau``
    is ``b`` clipped)."""
    n = b.shape[0]
    K = level_tau.shape[0]
    for k in range(K):
        scales[k] = 1.0
    within = True
    for j in range(n):
        acc = b[j]
        for k in range(K):
            acc += level_tau[k, j]
        tau[j] = acc
        if abs(acc) > limits[j]:
            within = False
    if within:
        return False
    for k in range(K - 1, -1, -1):
        lo = 0.0
        hi = 1.0
        ok = True
        for j in range(n):
            c = b[j]
            for i in range(k):
                c += level_tau[i, j]
            d = level_tau[k, j]
            lim = limits[j]
            if d == 0.0:
                if abs(c) > lim:
                    ok = False
                    break
                continue
            a1 = (-lim - c) / d
            a2 = (lim - c) / d
            if a1 > a2:
                a1, a2 = a2, a1
            lo = max(lo, a1)
            hi = min(hi, a2)
            if lo > hi:
                ok = False
                break
        if ok:
            scales[k] = hi
            for j in range(n):
                c = b[j]
                for i in range(k):
                    c += level_tau[i, j]
                # the clip only removes rounding: hi puts every joint within its limit
                tau[j] = min(limits[j], max(-limits[j], c + hi * level_tau[k, j]))
            return False
        scales[k] = 0.0
    for j in range(n):
        tau[j] = min(limits[j], max(-limits[j], b[j]))
    return True
