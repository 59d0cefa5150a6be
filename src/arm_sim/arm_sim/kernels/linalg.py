"""Small dense linear algebra of the numeric core: finiteness, Cholesky factor and
solve, the inverse of a symmetric positive definite matrix."""

from __future__ import annotations

import math

import numpy as np

from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def all_finite(a):
    """True if no value of the 1-D ``a`` is NaN or infinite."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    return True


@njit
def cholesky_factor(A):
    """Overwrite the lower triangle of a symmetric positive-definite ``A`` with its
    Cholesky factor ``L`` (``A = L L^T``).  Returns False for a non-positive pivot
    (``A`` is not positive definite), True otherwise."""
    n = A.shape[0]
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= A[i, k] * A[j, k]
            A[i, j] = v / d
    return True


@njit
def solve_factored(L, x):
    """Solve ``L L^T y = x`` in place with the factor of :func:`cholesky_factor`."""
    n = x.shape[0]
    for i in range(n):
        v = x[i]
        for k in range(i):
            v -= L[i, k] * x[k]
        x[i] = v / L[i, i]
    for i in range(n - 1, -1, -1):
        v = x[i]
        for k in range(i + 1, n):
            v -= L[k, i] * x[k]
        x[i] = v / L[i, i]


@njit
def cholesky_solve(A, x):
    """Solve ``A y = x`` in place for a symmetric positive-definite ``A`` (A is
    overwritten by its factor, x by y).  Returns False if A is not positive definite."""
    if not cholesky_factor(A):
        return False
    solve_factored(A, x)
    return True


@njit
def spd_inverse(A, out):
    """``out = A^-1`` for a symmetric positive-definite ``A`` (A is left unchanged).
    Returns False if ``A`` is not positive definite."""
    n = A.shape[0]
    L = A.copy()
    if not cholesky_factor(L):
        return False
    col = np.empty(n)
    for j in range(n):
        col[:] = 0.0
        col[j] = 1.0
        solve_factored(L, col)
        for i in range(n):
            out[i, j] = col[i]
    return True
