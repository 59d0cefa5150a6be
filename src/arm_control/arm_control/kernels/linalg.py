"""Damped inverses of the stack: the C1 ramp, damped reciprocals, a symmetric
eigen-decomposition, the damped pseudo-inverse of a PSD matrix and a small matmul."""

from __future__ import annotations

import math

import numpy as np

from arm_control.kernels.layout import NULL_FRACTION
from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def smoothstep(x):
    """C1 ramp from 0 (x <= 0) to 1 (x >= 1)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


@njit
def damped_inverse(s, eps):
    """Selectively damped ``1/s``: exact above ``eps``, ``s / (s^2 + lam^2)`` with
    ``lam^2 = (1 - (s/eps)^2) eps^2`` below it, 0 at or below 0."""
    if s >= eps:
        return 1.0 / s
    if s <= 0.0:
        return 0.0
    lam2 = (1.0 - (s / eps) ** 2) * eps * eps
    return s / (s * s + lam2)


@njit
def symmetric_eigen(M, w, V):
    """Eigenvalues ``w`` and eigenvectors (columns of ``V``) of a symmetric ``M``
    by cyclic Jacobi rotations (M is left unchanged)."""
    m = M.shape[0]
    a = M.copy()
    for i in range(m):
        for j in range(m):
            V[i, j] = 0.0
        V[i, i] = 1.0
    scale = 0.0
    for i in range(m):
        for j in range(m):
            scale += a[i, j] * a[i, j]
    for _sweep in range(60):
        off = 0.0
        for i in range(m):
            for j in range(i + 1, m):
                off += a[i, j] * a[i, j]
        if off <= 1e-30 * scale or off == 0.0:
            break
        for p in range(m):
            for q in range(p + 1, m):
                apq = a[p, q]
                if apq == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(m):  # columns p, q
                    akp = a[k, p]
                    akq = a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(m):  # rows p, q
                    apk = a[p, k]
                    aqk = a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(m):
                    vkp = V[k, p]
                    vkq = V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    for i in range(m):
        w[i] = a[i, i]


@njit
def projector_inverse(s, eps):
    """The ``1/s`` the null-space projector uses: exact down to ``2 eps0``
    (``eps0 = NULL_FRACTION eps``), ramped smoothly to 0 at ``eps0`` and below, so that a
    direction leaves the projector continuously only where it is numerically gone."""
    e0 = NULL_FRACTION * eps
    if s >= 2.0 * e0:
        return 1.0 / s
    if s <= e0:
        return 0.0
    return smoothstep((s - e0) / e0) / s


@njit
def damped_pinv_psd(M, eps, out, proj):
    """``out`` = the selectively damped pseudo-inverse of a symmetric positive
    semi-definite ``M`` and ``proj`` the near-exact one: with ``M = V diag(s) V^T`` each
    eigenvalue becomes :func:`damped_inverse` ``(s, eps)`` in ``out`` (the level's force)
    and :func:`projector_inverse` ``(s, eps)`` in ``proj`` (its null-space projector).
    Returns the numerical rank (eigenvalues >= eps)."""
    m = M.shape[0]
    if m == 1:
        s = M[0, 0]
        out[0, 0] = damped_inverse(s, eps)
        proj[0, 0] = projector_inverse(s, eps)
        return 1 if s >= eps else 0
    if m == 2:  # closed form when well conditioned: the common case of an x, y task
        a = M[0, 0]
        b = M[0, 1]
        c = M[1, 1]
        half_tr = 0.5 * (a + c)
        root = math.hypot(0.5 * (a - c), b)
        if half_tr - root >= eps:
            det = a * c - b * b
            out[0, 0] = proj[0, 0] = c / det
            out[0, 1] = proj[0, 1] = -b / det
            out[1, 0] = proj[1, 0] = -b / det
            out[1, 1] = proj[1, 1] = a / det
            return 2
    w = np.empty(m)
    wp = np.empty(m)
    V = np.empty((m, m))
    symmetric_eigen(M, w, V)
    rank = 0
    for k in range(m):
        if w[k] >= eps:
            rank += 1
        wp[k] = projector_inverse(w[k], eps)
        w[k] = damped_inverse(w[k], eps)
    for i in range(m):
        for j in range(m):
            acc = 0.0
            accp = 0.0
            for k in range(m):
                acc += V[i, k] * w[k] * V[j, k]
                accp += V[i, k] * wp[k] * V[j, k]
            out[i, j] = acc
            proj[i, j] = accp
    return rank


@njit
def matmul(A, B):
    """``A @ B`` for small matrices (numba's own needs a BLAS through SciPy)."""
    out = np.zeros((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]
    return out
