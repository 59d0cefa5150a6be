"""Kinematics and dynamics of the planar arm: joint positions, the end effector, the
mass matrix, bias and gravity, the operational terms (J, J-dot qd) and the kinetic
energy's gradient."""

from __future__ import annotations

import math

import numpy as np

from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


@njit
def kinematics(geom, q, c, s, px, py, cx, cy):
    """cos/sin of the absolute angles ``phi_i`` (c, s), joint positions (px, py: N+1
    points, the base first, the end effector last) and COM positions (cx, cy)."""
    n = q.shape[0]
    phi = 0.0
    x = 0.0
    y = 0.0
    px[0] = 0.0
    py[0] = 0.0
    for i in range(n):
        phi += q[i]
        ci = math.cos(phi)
        si = math.sin(phi)
        c[i] = ci
        s[i] = si
        r = geom[2, i]
        cx[i] = x + r * ci
        cy[i] = y + r * si
        x += geom[0, i] * ci
        y += geom[0, i] * si
        px[i + 1] = x
        py[i + 1] = y


@njit
def end_effector(geom, q, X):
    """``X = [theta, x, y]`` of the end effector: ``theta = sum q``,
    ``x = sum_i l_i cos(phi_i)``, ``y = sum_i l_i sin(phi_i)``."""
    phi = 0.0
    x = 0.0
    y = 0.0
    for i in range(q.shape[0]):
        phi += q[i]
        x += geom[0, i] * math.cos(phi)
        y += geom[0, i] * math.sin(phi)
    X[0] = phi
    X[1] = x
    X[2] = y


@njit
def dynamics(geom, g, q, qd, A, bias, grav, c, s, px, py, cx, cy, fxs, fys):
    """Mass matrix ``A``, bias ``b = c(q, qd) + g(q)`` and gravity torques for one state.

    With ``P_j`` the position of joint j and ``C_i`` the COM of link i,
    ``A_jk = sum_{i >= max(j,k)} m_i (C_i - P_j).(C_i - P_k) + I_i``,
    ``g_j = g sum_{i >= j} m_i (C_i - P_j)_x``  (gradient of sum m_i g y_i),
    ``c_j = sum_{i >= j} ((C_i - P_j) x m_i a_i)_z`` where ``a_i`` is the COM
    acceleration at zero joint acceleration: ``a_i = -sum_{k<i} l_k w_k^2 e_k
    - r_i w_i^2 e_i`` with ``w_i = qd_1 + .. + qd_i``.  Suffix sums over
    ``i >= k`` make each entry O(1).  Also fills the kinematics (c, s, px, py, cx, cy);
    ``fxs, fys`` (N,) are scratch for the COM inertial forces.
    """
    n = q.shape[0]
    kinematics(geom, q, c, s, px, py, cx, cy)
    s0 = 0.0
    s1x = 0.0
    s1y = 0.0
    s2 = 0.0
    fx = 0.0
    fy = 0.0
    mom = 0.0
    # COM inertial forces f_i = m_i a_i at qdd = 0 need prefix sums; collect them first
    axp = 0.0
    ayp = 0.0
    w = 0.0
    for i in range(n):
        w += qd[i]
        w2 = w * w
        wc = w2 * c[i]
        ws = w2 * s[i]
        fxs[i] = geom[1, i] * (axp - geom[2, i] * wc)
        fys[i] = geom[1, i] * (ayp - geom[2, i] * ws)
        axp -= geom[0, i] * wc
        ayp -= geom[0, i] * ws
    for k in range(n - 1, -1, -1):
        mk = geom[1, k]
        cxk = cx[k]
        cyk = cy[k]
        s0 += mk
        s1x += mk * cxk
        s1y += mk * cyk
        s2 += mk * (cxk * cxk + cyk * cyk) + geom[3, k]
        fx += fxs[k]
        fy += fys[k]
        mom += cxk * fys[k] - cyk * fxs[k]
        pkx = px[k]
        pky = py[k]
        gk = g * (s1x - pkx * s0)
        grav[k] = gk
        bias[k] = gk + mom - (pkx * fy - pky * fx)
        # A_jk for j <= k:  s2 - s1.(P_j + P_k) + s0 P_j.P_k
        base = s2 - s1x * pkx - s1y * pky
        ux = s0 * pkx - s1x
        uy = s0 * pky - s1y
        for j in range(k + 1):
            v = base + px[j] * ux + py[j] * uy
            A[k, j] = v
            A[j, k] = v


@njit
def compute_terms(geom, g, q, qd, P, C, X, Xd, J, Jdq, A, bias, grav):
    """Every term of one state: joint positions ``P (N+1, 2)``, COM positions
    ``C (N, 2)``, ``X = [theta, x, y]``, ``Xd = J qd``, ``J (3, N)`` (rows
    ``J_R = [1 .. 1]`` and ``J_p`` with column k ``z x (p_ee - P_k)``),
    ``J-dot qd (3,)``, ``A``, ``b`` and the gravity torques."""
    n = q.shape[0]
    c = np.empty(n)
    s = np.empty(n)
    px = np.empty(n + 1)
    py = np.empty(n + 1)
    cx = np.empty(n)
    cy = np.empty(n)
    dynamics(geom, g, q, qd, A, bias, grav, c, s, px, py, cx, cy, np.empty(n), np.empty(n))
    ex = px[n]
    ey = py[n]
    theta = 0.0
    xd0 = 0.0
    xd1 = 0.0
    xd2 = 0.0
    ax = 0.0
    ay = 0.0
    w = 0.0
    for k in range(n):
        P[k, 0] = px[k]
        P[k, 1] = py[k]
        C[k, 0] = cx[k]
        C[k, 1] = cy[k]
        theta += q[k]
        jx = py[k] - ey
        jy = ex - px[k]
        J[0, k] = 1.0
        J[1, k] = jx
        J[2, k] = jy
        xd0 += qd[k]
        xd1 += jx * qd[k]
        xd2 += jy * qd[k]
        w += qd[k]
        w2 = w * w
        ax -= geom[0, k] * w2 * c[k]
        ay -= geom[0, k] * w2 * s[k]
    P[n, 0] = ex
    P[n, 1] = ey
    X[0] = theta
    X[1] = ex
    X[2] = ey
    Xd[0] = xd0
    Xd[1] = xd1
    Xd[2] = xd2
    Jdq[0] = 0.0
    Jdq[1] = ax
    Jdq[2] = ay


@njit
def kinetic_gradient(geom, q, qd, out):
    """``out = dT/dq`` with ``T = 1/2 qd^T A(q) qd``: ``sum_k m_k v_k . dv_k/dq_i`` over
    the links' COM velocities ``v_k = sum_{j<k} l_j w_j u_j' + r_k w_k u_k'`` (``u_j``
    along link j, ``u_j'`` its normal, ``w_j = qd_1 + .. + qd_j``), with
    ``dv_k/dq_i = -sum_{j=i..k} rho_j w_j u_j`` (``rho_j = l_j`` below k, ``r_k`` at k);
    the links' spin energy ``1/2 I_k w_k^2`` does not depend on q."""
    n = q.shape[0]
    c = np.empty(n)
    s = np.empty(n)
    w = np.empty(n)
    phi = 0.0
    acc = 0.0
    for j in range(n):
        phi += q[j]
        acc += qd[j]
        c[j] = math.cos(phi)
        s[j] = math.sin(phi)
        w[j] = acc
    for i in range(n):
        out[i] = 0.0
    for k in range(n):
        vx = 0.0
        vy = 0.0
        for j in range(k + 1):
            rho = geom[2, k] if j == k else geom[0, j]
            vx -= rho * w[j] * s[j]
            vy += rho * w[j] * c[j]
        m = geom[1, k]
        gx = 0.0  # dv_k/dq_i, accumulated from j = k down to i
        gy = 0.0
        for i in range(k, -1, -1):
            rho = geom[2, k] if i == k else geom[0, i]
            gx -= rho * w[i] * c[i]
            gy -= rho * w[i] * s[i]
            out[i] += m * (vx * gx + vy * gy)
