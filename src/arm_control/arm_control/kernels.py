"""The compiled numeric core of the controller: task rows, damped inverses, the stack.

Each task writes its rows into one block of a ``(M, N + 4)`` array (M rows
over all levels, N joints) with the columns

    [ J (N) | J-dot qd | Xdd_ref | X_des - X | activation h ]

(:data:`JDQ`, :data:`ACC`, :data:`ERR`, :data:`H` are the offsets past N), and
:func:`stack_torque` runs the prioritised recursion of :mod:`arm_control.stack`
over those rows.  ``Xdd_ref`` is the acceleration an equality row asks for, or
the least one an inequality (barrier) row allows; ``h`` is written by the
stack: 1 for a row in the hierarchy, 0 for a barrier row it left out.  These functions are the one implementation of each formula;
the task classes and :class:`~arm_control.stack.TaskStack` validate and call
them.  Only numpy and numba (through :func:`arm_sim.kernels.njit`) are used.
"""

from __future__ import annotations

import math

import numpy as np

from arm_sim import jit
from arm_sim import kernels as sim_kernels
from arm_sim.kernels import closest_point, njit, segment_parameter

# cached under the key of this file and of the arm_sim kernels it inlines
jit.register(__file__, depends=(sim_kernels.__file__,))

__all__ = [
    "ACC",
    "ERR",
    "H",
    "JDQ",
    "NULL_FRACTION",
    "damped_inverse",
    "damped_pinv_psd",
    "joint_limit_rows",
    "joint_rows",
    "limit_levels",
    "obstacle_rows",
    "operational_rows",
    "projector_inverse",
    "sample_piecewise",
    "smoothstep",
    "stack_torque",
    "symmetric_eigen",
]

JDQ, ACC, ERR, H = 0, 1, 2, 3  # column offsets after the N Jacobian columns
# the kinds of closest pair between a body and an obstacle segment (see _closest_pair)
POINT_TO_INTERIOR = 0  # a body end point against the obstacle's interior
POINT_TO_POINT = 1  # a body end point against an obstacle end point
INTERIOR_TO_POINT = 2  # the link's interior against an obstacle end point
NULL_FRACTION = 1e-6  # projector directions below this fraction of eps leave it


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
def _body_point(P, qd, k, s, Jrow, jdq):
    """The point at distance ``s`` along link ``k`` (from joint k, ``P (N+1, 2)`` the joint
    positions): its position (px, py), Jacobian (2, N) into ``Jrow`` (column j <= k is
    ``z x (p - P_j)``, 0 beyond) and drift ``J-dot qd`` into ``jdq`` (2,):
    ``-sum_{i<k} l_i w_i^2 u_i - s w_k^2 u_k`` with ``w_i = qd_1 + .. + qd_i`` and ``u_i``
    the unit vector along link i.  Returns (px, py)."""
    n = qd.shape[0]
    ux = P[k + 1, 0] - P[k, 0]
    uy = P[k + 1, 1] - P[k, 1]
    lk = math.hypot(ux, uy)
    ux /= lk
    uy /= lk
    px = P[k, 0] + s * ux
    py = P[k, 1] + s * uy
    w = 0.0
    ax = 0.0
    ay = 0.0
    for j in range(n):
        if j <= k:
            Jrow[0, j] = P[j, 1] - py
            Jrow[1, j] = px - P[j, 0]
            w += qd[j]
            if j < k:  # the whole link j
                ax -= w * w * (P[j + 1, 0] - P[j, 0])
                ay -= w * w * (P[j + 1, 1] - P[j, 1])
            else:
                ax -= w * w * s * ux
                ay -= w * w * s * uy
        else:
            Jrow[0, j] = 0.0
            Jrow[1, j] = 0.0
    jdq[0] = ax
    jdq[1] = ay
    return px, py


@njit
def _closest_pair(P, k, seg, infinite):
    """The closest pair between link ``k`` (segment P[k] -> P[k+1]) and an obstacle
    segment (or its line): returns ``(s, cx, cy, kind)`` with ``s`` [m] along the link,
    ``(cx, cy)`` the obstacle point and ``kind`` one of :data:`POINT_TO_INTERIOR`,
    :data:`POINT_TO_POINT`, :data:`INTERIOR_TO_POINT`.
    In the plane the closest pair of two segments that do not cross always has an end
    point of one of them."""
    x1 = P[k, 0]
    y1 = P[k, 1]
    x2 = P[k + 1, 0]
    y2 = P[k + 1, 1]
    lk = math.hypot(x2 - x1, y2 - y1)
    best = math.inf
    bs = 0.0
    bcx = 0.0
    bcy = 0.0
    bkind = POINT_TO_INTERIOR
    for e in range(2):  # the link's end points against the obstacle
        ex = x1 if e == 0 else x2
        ey = y1 if e == 0 else y2
        cx, cy, at_end = closest_point(ex, ey, seg, infinite)
        d = math.hypot(ex - cx, ey - cy)
        if d < best:
            best = d
            bs = 0.0 if e == 0 else lk
            bcx = cx
            bcy = cy
            bkind = POINT_TO_POINT if at_end else POINT_TO_INTERIOR
    if not infinite:
        for e in range(2):  # the obstacle's end points against the link
            cx = seg[0] if e == 0 else seg[2]
            cy = seg[1] if e == 0 else seg[3]
            t = min(1.0, max(0.0, segment_parameter(cx, cy, x1, y1, x2, y2)))
            if t <= 0.0 or t >= 1.0:
                continue  # a link end point: covered above
            d = math.hypot(x1 + t * (x2 - x1) - cx, y1 + t * (y2 - y1) - cy)
            if d < best:
                best = d
                bs = t * lk
                bcx = cx
                bcy = cy
                bkind = INTERIOR_TO_POINT
    return bs, bcx, bcy, bkind


@njit
def _distance_row(P, qd, k, s, cx, cy, kind, seg, d_b, kp, kd, out, r, Jrow, jdq):
    """Row ``r`` of the barrier on the distance ``d`` between the point ``s`` along link
    ``k`` and the obstacle point ``(cx, cy)`` of the pair ``kind`` (see
    :func:`_closest_pair`): ``J_d = n^T J_p``, ``J-dot qd`` of ``d``, the least
    acceleration ``-kd d-dot - kp (d - d_b)`` and ``d_b - d``
    (see :mod:`arm_control.tasks.obstacle`)."""
    n = qd.shape[0]
    px, py = _body_point(P, qd, k, s, Jrow, jdq)
    wx = px - cx
    wy = py - cy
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
    vx = 0.0
    vy = 0.0
    for j in range(n):
        Jj = nx * Jrow[0, j] + ny * Jrow[1, j]
        out[r, j] = Jj
        dd += Jj * qd[j]
        vx += Jrow[0, j] * qd[j]
        vy += Jrow[1, j] * qd[j]
    jdot = nx * jdq[0] + ny * jdq[1]
    if d > 1e-12:
        if kind == POINT_TO_POINT:  # point to point: the normal turns with the velocity across it
            along = nx * vx + ny * vy
            ux = vx - along * nx
            uy = vy - along * ny
            jdot += (ux * ux + uy * uy) / d
        elif kind == INTERIOR_TO_POINT:  # the link slides and turns past an obstacle end point
            lx = P[k + 1, 0] - P[k, 0]
            ly = P[k + 1, 1] - P[k, 1]
            ll = math.hypot(lx, ly)
            lx /= ll
            ly /= ll
            sigma = ny * lx - nx * ly  # n . u_perp, with u_perp = (-uy, ux)
            w = 0.0
            ajx = 0.0  # velocity of joint k
            ajy = 0.0
            for j in range(k + 1):
                w += qd[j]
            for j in range(k):
                ajx += (P[j, 1] - P[k, 1]) * qd[j]
                ajy += (P[k, 0] - P[j, 0]) * qd[j]
            # n . (J-dot qd of the body point) equals n . (that of joint k): n is normal
            # to the link
            jdot += -2.0 * sigma * w * (lx * ajx + ly * ajy) - w * w * d
    out[r, n + JDQ] = jdot
    out[r, n + ACC] = -kd * dd - kp * (d - d_b)
    out[r, n + ERR] = d_b - d
    out[r, n + H] = 0.0


@njit
def obstacle_rows(segs, infinite, whole_arm, d_b, P, qd, kp, kd, out):
    """The barrier rows of every obstacle segment (see :mod:`arm_control.tasks.obstacle`):
    first the end effector against each segment, then, with ``whole_arm``, each link
    (a segment from joint k to joint k + 1) against each segment, at its closest pair.
    Each row is the lower bound ``J_d qdd + J-dot qd >= -kd d-dot - kp (d - d_b)``, with
    ``d_b`` [m] the barrier distance ``beta + margin``."""
    n = qd.shape[0]
    S = segs.shape[0]
    Jrow = np.empty((2, n))
    jdq = np.empty(2)
    last = n - 1
    lend = math.hypot(P[n, 0] - P[last, 0], P[n, 1] - P[last, 1])
    for i in range(S):
        seg = segs[i]
        cx, cy, at_end = closest_point(P[n, 0], P[n, 1], seg, infinite)
        kind = POINT_TO_POINT if at_end else POINT_TO_INTERIOR
        _distance_row(P, qd, last, lend, cx, cy, kind, seg, d_b, kp, kd, out, i, Jrow, jdq)
    if whole_arm:
        r = S
        for k in range(n):
            for i in range(S):
                seg = segs[i]
                s, cx, cy, kind = _closest_pair(P, k, seg, infinite)
                _distance_row(P, qd, k, s, cx, cy, kind, seg, d_b, kp, kd, out, r, Jrow, jdq)
                r += 1


@njit
def joint_limit_rows(q, qd, lower, upper, margin, kp, kd, out):
    """The barrier rows of the joint limits (see :mod:`arm_control.tasks.joint_limits`):
    per joint i, first its lower limit (``d = q_i - lower_i``, ``J = e_i``), then its
    upper one (``d = upper_i - q_i``, ``J = -e_i``); each row the lower bound
    ``d-ddot >= -kd d-dot - kp (d - margin)`` (``J-dot qd = 0``), and ``margin - d``."""
    n = q.shape[0]
    for r in range(2 * n):
        for j in range(n):
            out[r, j] = 0.0
    for i in range(n):
        for side in range(2):
            r = 2 * i + side
            if side == 0:
                d = q[i] - lower[i]
                dd = qd[i]
                out[r, i] = 1.0
            else:
                d = upper[i] - q[i]
                dd = -qd[i]
                out[r, i] = -1.0
            out[r, n + JDQ] = 0.0
            out[r, n + ACC] = -kd * dd - kp * (d - margin)
            out[r, n + ERR] = margin - d
            out[r, n + H] = 0.0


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
            Nmat -= _matmul(JpAinv.T, _matmul(Pinv, Jp))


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


# ------------------------------------------------------------------ limits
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
