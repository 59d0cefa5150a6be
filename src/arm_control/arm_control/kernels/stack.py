"""The prioritised recursion of :mod:`arm_control.stack` over the task rows, with its
active-set search over the barrier rows."""

from __future__ import annotations

import numpy as np

from arm_control.kernels.layout import ACC, JDQ, H
from arm_control.kernels.linalg import damped_pinv_psd, matmul
from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def _strict(Ainv, rows, starts, on, eps, level_tau, ranks):
    """The strict recursion over the rows with ``on[r]``: fills each level's torque
    (b excluded) and the rank of its ``J_k|prev``."""
    n = Ainv.shape[0]
    levels = starts.shape[0] - 1
    Nmat = np.eye(n)
    tau_tasks = np.zeros(n)
    sel = np.empty(rows.shape[0], dtype=np.int64)
    u = np.empty(n)
    for k in range(levels):
        m = 0
        for r in range(starts[k], starts[k + 1]):
            if on[r]:
                sel[m] = r
                m += 1
        if m == 0:
            for j in range(n):
                level_tau[k, j] = 0.0
            ranks[k] = 0
            continue
        Jp = np.zeros((m, n))  # J_k|prev = J_k N_{k-1}
        for i in range(m):
            r = sel[i]
            for j in range(n):
                acc = 0.0
                for c in range(n):
                    acc += rows[r, c] * Nmat[c, j]
                Jp[i, j] = acc
        JpAinv = matmul(Jp, Ainv)  # (m, N)
        Mm = matmul(JpAinv, Jp.T)  # J_k|prev A^-1 J_k|prev^T, (m, m)
        Lam = np.empty((m, m))
        Pinv = np.empty((m, m))
        ranks[k] = damped_pinv_psd(Mm, eps, Lam, Pinv)
        # minus what the levels above already do to this task: J_k A^-1 tau_{<k}
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += Ainv[i, j] * tau_tasks[j]
            u[i] = acc
        rhs = np.empty(m)
        for i in range(m):
            r = sel[i]
            acc = rows[r, n + ACC] - rows[r, n + JDQ]
            for j in range(n):
                acc -= rows[r, j] * u[j]
            rhs[i] = acc
        F = np.zeros(m)
        for i in range(m):
            for j in range(m):
                F[i] += Lam[i, j] * rhs[j]
        for j in range(n):
            acc = 0.0
            for i in range(m):
                acc += Jp[i, j] * F[i]
            level_tau[k, j] = acc
            tau_tasks[j] += acc
        if k < levels - 1:  # N_k = N_{k-1} - A^-1 Jp^T Pinv Jp (the near-exact inverse)
            Nmat -= matmul(JpAinv.T, matmul(Pinv, Jp))


@njit
def _row_accelerations(Ainv, rows, level_tau, lower_rows, u, acc):
    """``acc[r] = J_r qdd + J-dot_r qd`` with ``qdd = A^-1 sum_k tau_k`` (the model's
    acceleration under the stack's torque) for the rows flagged in ``lower_rows``."""
    n = Ainv.shape[0]
    for i in range(n):
        t = 0.0
        for j in range(n):
            s = 0.0
            for k in range(level_tau.shape[0]):
                s += level_tau[k, j]
            t += Ainv[i, j] * s
        u[i] = t
    for r in range(rows.shape[0]):
        if lower_rows[r]:
            a = rows[r, n + JDQ]
            for j in range(n):
                a += rows[r, j] * u[j]
            acc[r] = a


@njit
def _violation(rows, n, r, acc):
    """How far row r's acceleration falls short of its bound, less a tolerance of
    1e-6 (1 + |bound|) (rounding and the damping of near-dependent rows)."""
    bound = rows[r, n + ACC]
    return bound - acc[r] - 1e-6 * (1.0 + abs(bound))


@njit
def stack_torque(Ainv, b, rows, starts, lower, eps, tau, level_tau, ranks):
    """The stack's torque ``tau = sum_k tau_k + b`` from the rows of every level (level
    ``k`` owns rows ``starts[k]:starts[k+1]``): fills ``tau (N,)``, ``level_tau (K, N)``,
    ``ranks (K,)`` and each row's activation (column H: 1 in the hierarchy, 0 out of
    it).  Returns the number of barrier rows it kept in the hierarchy.

    Rows of a level with ``lower[k]`` are inequalities ``J qdd + J-dot qd >= Xdd_ref``
    (barriers); the others are equalities.  The inequality rows in the hierarchy (the
    active set W, empty at first) are found in two phases, each step one strict solve:

    1. while a row outside W is violated by the solution, add the most violated one;
    2. while some row of W can leave with every row outside W still satisfied, remove
       the one that leaves the most slack.

    Phase 1 ends after at most one addition per row (rows only join), phase 2 after
    at most |W| removals, and it never makes the solution infeasible again, so the
    search always settles: its cost grows with the number of rows, never with their
    combinations.  A row joins exactly when the solution without it would cross its
    bound, so the torque is continuous as barriers engage and release.
    """
    n = Ainv.shape[0]
    total = rows.shape[0]
    levels = starts.shape[0] - 1
    on = np.empty(total, dtype=np.bool_)
    lower_rows = np.zeros(total, dtype=np.bool_)
    any_lower = False
    for k in range(levels):
        for r in range(starts[k], starts[k + 1]):
            lower_rows[r] = lower[k]
            on[r] = not lower[k]
            if lower[k]:
                any_lower = True
    _strict(Ainv, rows, starts, on, eps, level_tau, ranks)
    if any_lower:
        u = np.empty(n)
        acc = np.zeros(total)
        for _add in range(total):  # phase 1: add the most violated row
            _row_accelerations(Ainv, rows, level_tau, lower_rows, u, acc)
            worst = -1
            worst_gap = 0.0
            for r in range(total):
                if lower_rows[r] and not on[r]:
                    gap = _violation(rows, n, r, acc)
                    if gap > worst_gap:
                        worst = r
                        worst_gap = gap
            if worst < 0:
                break
            on[worst] = True
            _strict(Ainv, rows, starts, on, eps, level_tau, ranks)
        trial_tau = np.empty_like(level_tau)
        trial_ranks = np.empty_like(ranks)
        best_tau = np.empty_like(level_tau)
        best_ranks = np.empty_like(ranks)
        for _release in range(total):  # phase 2: drop rows that are not needed
            best = -1
            best_slack = 0.0
            for r in range(total):
                if not (lower_rows[r] and on[r]):
                    continue
                on[r] = False
                _strict(Ainv, rows, starts, on, eps, trial_tau, trial_ranks)
                _row_accelerations(Ainv, rows, trial_tau, lower_rows, u, acc)
                feasible = True
                for j in range(total):
                    if lower_rows[j] and not on[j] and _violation(rows, n, j, acc) > 0.0:
                        feasible = False
                        break
                on[r] = True
                slack = -_violation(rows, n, r, acc)
                if feasible and slack > best_slack:
                    best = r
                    best_slack = slack
                    best_tau[:, :] = trial_tau
                    best_ranks[:] = trial_ranks
            if best < 0:
                break
            on[best] = False
            level_tau[:, :] = best_tau
            ranks[:] = best_ranks
    active = 0  # the barrier rows kept in the hierarchy
    for r in range(total):
        rows[r, n + H] = 1.0 if on[r] else 0.0
        if on[r] and lower_rows[r]:
            active += 1
    _total(b, level_tau, tau)
    return active


@njit
def _total(b, level_tau, tau):
    for j in range(b.shape[0]):
        acc = b[j]
        for k in range(level_tau.shape[0]):
            acc += level_tau[k, j]
        tau[j] = acc
