"""The compiled numeric core of the controller: task rows, damped inverses, the stack.

Each task writes its rows into one block of a ``(M, N + 4)`` array (M rows
over all levels, N joints) with the columns

    [ J (N) | J-dot qd | Xdd_ref | X_des - X | activation h ]

(:data:`JDQ`, :data:`ACC`, :data:`ERR`, :data:`H` are the offsets past N), and
:func:`stack_torque` runs the prioritised recursion of :mod:`arm_control.stack`
over those rows.  These functions are the one implementation of each formula;
the task classes and :class:`~arm_control.stack.TaskStack` validate and call
them.  Only numpy and numba (through :func:`arm_sim.kernels.njit`) are used.
"""

from __future__ import annotations

import math

import numpy as np

from arm_sim.kernels import closest_point, njit

__all__ = [
    "ACC",
    "ERR",
    "H",
    "JDQ",
    "MAX_BLENDED_ROWS",
    "damped_inverse",
    "damped_pinv_psd",
    "joint_rows",
    "obstacle_rows",
    "operational_rows",
    "sample_piecewise",
    "smoothstep",
    "stack_torque",
    "symmetric_eigen",
]

JDQ, ACC, ERR, H = 0, 1, 2, 3  # column offsets after the N Jacobian columns
MAX_BLENDED_ROWS = 6  # partly active rows blended at once (2^k strict passes)


@njit
def smoothstep(x):
    """C1 ramp from 0 (x <= 0) to 1 (x >= 1)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


# ----------------------------------------------------------------- task rows
@njit
def joint_rows(q, qd, pos, vel, acc, kp, kd, out):
    """``X = q``: ``J = I``, ``J-dot qd = 0``, ``Xdd_ref = qdd_des + kp (q_des - q) +
    kd (qd_des - qd)``."""
    n = q.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
        out[i, i] = 1.0
        e = pos[i] - q[i]
        out[i, n + JDQ] = 0.0
        out[i, n + ACC] = acc[i] + kp * e + kd * (vel[i] - qd[i])
        out[i, n + ERR] = e
        out[i, n + H] = 1.0


@njit
def operational_rows(idx, X, Xd, J, Jdq, pos, vel, acc, kp, kd, out):
    """Rows ``idx`` of ``[theta, x, y]``: the model's J and J-dot qd rows, ``Xdd_ref =
    Xdd_des + kp (X_des - X) + kd (Xd_des - J qd)``."""
    n = J.shape[1]
    for r in range(idx.shape[0]):
        k = idx[r]
        for j in range(n):
            out[r, j] = J[k, j]
        e = pos[r] - X[k]
        out[r, n + JDQ] = Jdq[k]
        out[r, n + ACC] = acc[r] + kp * e + kd * (vel[r] - Xd[k])
        out[r, n + ERR] = e
        out[r, n + H] = 1.0


@njit
def obstacle_rows(segs, infinite, beta, margin, X, Xd, J, Jdq, qd, pos, kp, kd, out):
    """One row per segment: the end effector's distance ``d`` along the unit normal
    ``n`` from the closest obstacle point (see :mod:`arm_control.tasks.obstacle`):
    ``J_d = n^T J_p``, ``J-dot qd = n^T (J_p-dot qd) + |pd_perp|^2 / d`` at a segment
    end, ``dd_ref = 2 kp (d* - d) - kd d-dot`` with ``d* = pos``, and the activation
    ``smoothstep((beta + margin - d) / (margin / 2))``."""
    n = J.shape[1]
    p_x = X[1]
    p_y = X[2]
    v_x = Xd[1]
    v_y = Xd[2]
    far = beta + margin
    span = 0.5 * margin
    for r in range(segs.shape[0]):
        seg = segs[r]
        cx, cy, at_end = closest_point(p_x, p_y, seg, infinite)
        wx = p_x - cx
        wy = p_y - cy
        d = math.hypot(wx, wy)
        if d > 1e-12:
            nx = wx / d
            ny = wy / d
        else:  # on the obstacle: push to the left of p1 -> p2
            ax = seg[2] - seg[0]
            ay = seg[3] - seg[1]
            la = math.hypot(ax, ay)
            nx = -ay / la
            ny = ax / la
        dd = 0.0
        for j in range(n):
            Jj = nx * J[1, j] + ny * J[2, j]
            out[r, j] = Jj
            dd += Jj * qd[j]
        jdot = nx * Jdq[1] + ny * Jdq[2]
        if at_end and d > 1e-12:
            along = nx * v_x + ny * v_y
            ux = v_x - along * nx
            uy = v_y - along * ny
            jdot += (ux * ux + uy * uy) / d
        out[r, n + JDQ] = jdot
        out[r, n + ACC] = 2.0 * kp * (pos[r] - d) - kd * dd
        out[r, n + ERR] = pos[r] - d
        out[r, n + H] = smoothstep((far - d) / span)


# --------------------------------------------------------- damped inverses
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
def damped_pinv_psd(M, eps, out):
    """``out`` = the selectively damped pseudo-inverse of a symmetric positive
    semi-definite ``M``: with ``M = V diag(s) V^T`` each eigenvalue becomes
    :func:`damped_inverse` ``(s, eps)``.  Returns the numerical rank (eigenvalues
    >= eps)."""
    m = M.shape[0]
    if m == 1:
        s = M[0, 0]
        out[0, 0] = damped_inverse(s, eps)
        return 1 if s >= eps else 0
    if m == 2:  # closed form when well conditioned: the common case of an x, y task
        a = M[0, 0]
        b = M[0, 1]
        c = M[1, 1]
        half_tr = 0.5 * (a + c)
        root = math.hypot(0.5 * (a - c), b)
        if half_tr - root >= eps:
            det = a * c - b * b
            out[0, 0] = c / det
            out[0, 1] = -b / det
            out[1, 0] = -b / det
            out[1, 1] = a / det
            return 2
    w = np.empty(m)
    V = np.empty((m, m))
    symmetric_eigen(M, w, V)
    rank = 0
    for k in range(m):
        if w[k] >= eps:
            rank += 1
        w[k] = damped_inverse(w[k], eps)
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += V[i, k] * w[k] * V[j, k]
            out[i, j] = acc
    return rank


# ------------------------------------------------------------------- stack
@njit
def _matmul(A, B):
    """``A @ B`` for small matrices (numba's own needs a BLAS through SciPy)."""
    out = np.zeros((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]
    return out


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
        JpAinv = _matmul(Jp, Ainv)  # (m, N)
        Mm = _matmul(JpAinv, Jp.T)  # J_k|prev A^-1 J_k|prev^T, (m, m)
        Lam = np.empty((m, m))
        ranks[k] = damped_pinv_psd(Mm, eps, Lam)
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
        if k < levels - 1:  # N_k = N_{k-1} - Jbar_k|prev J_k|prev, Jbar = A^-1 Jp^T Lam
            Nmat -= _matmul(JpAinv.T, _matmul(Lam, Jp))


@njit
def stack_torque(Ainv, b, rows, starts, eps, tau, level_tau, ranks):
    """The stack's torque ``tau = sum_k tau_k + b`` from the rows of every level
    (level ``k`` owns rows ``starts[k]:starts[k+1]``): fills ``tau (N,)``,
    ``level_tau (K, N)`` and ``ranks (K,)`` and returns the number of partly
    active rows blended, or -1 if there are more than :data:`MAX_BLENDED_ROWS`
    (nothing is filled then).

    Rows with activation 0 are left out and rows with activation 1 are in the
    strict hierarchy; with partly active rows the torque is the blend
    ``sum over on/off choices of prod(h or 1 - h) tau(choice)`` of strict torques.
    """
    n = Ainv.shape[0]
    total = rows.shape[0]
    levels = starts.shape[0] - 1
    on = np.empty(total, dtype=np.bool_)
    partial = np.empty(total, dtype=np.int64)
    p = 0
    for r in range(total):
        h = rows[r, n + H]
        on[r] = h >= 1.0
        if 0.0 < h < 1.0:
            partial[p] = r
            p += 1
    if p > MAX_BLENDED_ROWS:
        return -1
    if p == 0:
        _strict(Ainv, rows, starts, on, eps, level_tau, ranks)
        _total(b, level_tau, tau)
        return 0
    for k in range(levels):
        for j in range(n):
            level_tau[k, j] = 0.0
    taus = np.empty((levels, n))
    combo_ranks = np.empty(levels, dtype=np.int64)
    best = -1.0
    for combo in range(1 << p):
        weight = 1.0
        for bit in range(p):
            r = partial[bit]
            h = rows[r, n + H]
            if (combo >> bit) & 1:
                on[r] = True
                weight *= h
            else:
                on[r] = False
                weight *= 1.0 - h
        _strict(Ainv, rows, starts, on, eps, taus, combo_ranks)
        for k in range(levels):
            for j in range(n):
                level_tau[k, j] += weight * taus[k, j]
        if weight > best:
            best = weight
            for k in range(levels):
                ranks[k] = combo_ranks[k]
    _total(b, level_tau, tau)
    return p


@njit
def _total(b, level_tau, tau):
    for j in range(b.shape[0]):
        acc = b[j]
        for k in range(level_tau.shape[0]):
            acc += level_tau[k, j]
        tau[j] = acc


# ------------------------------------------------------------- trajectories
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
