"""The barrier rows of the obstacles (:mod:`arm_control.tasks.obstacle`; the formulas
are in its docstring)."""

from __future__ import annotations

import math

import numpy as np

from arm_control.kernels.layout import ACC, ERR, JDQ, H
from arm_sim import jit
from arm_sim.jit import njit
from arm_sim.kernels import closest_point, segment_parameter

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports

POINT_TO_INTERIOR = 0  # a body end point against the obstacle's interior
POINT_TO_POINT = 1  # a body end point against an obstacle end point
INTERIOR_TO_POINT = 2  # the link's interior against an obstacle end point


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
