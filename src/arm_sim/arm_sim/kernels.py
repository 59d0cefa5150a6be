"""The compiled numeric core of the arm: kinematics, dynamics, friction and RK4.

Each function here is the one implementation of its formula; :mod:`arm_sim.model`
and :mod:`arm_sim.physics` validate their inputs and call these.  They are
compiled by numba (``njit``, cached on disk by :mod:`arm_sim.jit`, keyed by
the kernel sources, so only the first run of a fresh install or of an edited
kernel pays the compile time) and keep the N-link
loops readable: plain loops over links, no small-array numpy calls.

The arm is passed as ``geom``, a ``(4, N)`` float array with rows link length
``l`` [m], mass ``m`` [kg], centre-of-mass distance ``r = com_fraction * l``
[m] and inertia ``I`` [kg m^2], and the gravity ``g`` [m/s^2] (along -y).
Outputs are written into arrays the caller owns; the scratch arrays a kernel
needs (a few of length N) are allocated inside the call.

Conventions are the model's: ``phi_i = q_1 + .. + q_i``, operational rows
``[theta, x, y]``.  Only numpy and numba are imported.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from arm_sim import jit

jit.register(__file__)  # cached under the key of this file's contents

__all__ = [
    "all_finite",
    "closest_point",
    "cholesky_factor",
    "cholesky_solve",
    "compute_terms",
    "dynamics",
    "end_effector",
    "forward_dynamics",
    "friction_torques",
    "kinematics",
    "joint_stop",
    "kinetic_gradient",
    "njit",
    "rk4_step",
    "saturate",
    "segment_parameter",
    "solve_factored",
    "spd_inverse",
]


def njit(fn):
    """Compile ``fn`` in nopython mode, cached on disk (the core's one decorator).

    Kernels are inlined where another kernel calls them: a call between compiled
    functions passes each array with reference counting, which for the 3-link arm
    costs more than the arithmetic.
    """
    return numba.njit(cache=True, nogil=True, inline="always")(fn)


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
def all_finite(a):
    """True if no value of the 1-D ``a`` is NaN or infinite."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    return True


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


@njit
def forward_dynamics(geom, g, q, qd, tau, qdd):
    """``qdd = A(q)^-1 (tau - b(q, qd))`` for a net joint torque ``tau``.
    Returns False if the mass matrix is not positive definite."""
    n = q.shape[0]
    return _forward_dynamics(geom, g, q, qd, tau, qdd, np.empty((n, n)), np.empty((10, n + 1)))


@njit
def _forward_dynamics(geom, g, q, qd, tau, qdd, A, work):
    """:func:`forward_dynamics` with the caller's scratch: ``A (N, N)``, ``work (10, N+1)``."""
    n = q.shape[0]
    bias = work[0, :n]
    dynamics(
        geom, g, q, qd, A, bias, work[1, :n], work[2, :n], work[3, :n],
        work[4], work[5], work[6, :n], work[7, :n], work[8, :n], work[9, :n],
    )  # fmt: skip
    for i in range(n):
        qdd[i] = tau[i] - bias[i]
    return cholesky_solve(A, qdd)


@njit
def friction_torques(fric, vs, ve, qd, out):
    """Per joint ``tau_f(v) = (F_c + (F_s - F_c) exp(-(v/v_s)^2)) tanh(v/v_eps) + F_v v``
    with ``fric`` rows ``F_v, F_c, F_s``, the Stribeck velocity ``vs`` and the
    stiction width ``ve`` (see :mod:`arm_sim.physics`)."""
    for i in range(qd.shape[0]):
        v = qd[i]
        fc = fric[1, i]
        fs = fric[2, i]
        level = fc
        if fs != fc:
            z = v / vs
            level = fc + (fs - fc) * math.exp(-z * z)
        out[i] = level * math.tanh(v / ve) + fric[0, i] * v


@njit
def _accel(geom, g, fric, vs, ve, q, qd, tau, tf, net, out, A, work):
    friction_torques(fric, vs, ve, qd, tf)
    for i in range(q.shape[0]):
        net[i] = tau[i] - tf[i]
    return _forward_dynamics(geom, g, q, qd, net, out, A, work)


@njit
def saturate(tau_cmd, limits, tau, sat):
    """``tau = clip(tau_cmd, -limits, limits)``, ``sat`` flags the clipped joints.
    Returns False (and changes nothing) if ``tau_cmd`` is not finite."""
    n = tau_cmd.shape[0]
    for i in range(n):
        if not math.isfinite(tau_cmd[i]):
            return False
    for i in range(n):
        v = tau_cmd[i]
        lim = limits[i]
        tau[i] = min(max(v, -lim), lim)
        sat[i] = tau[i] != v
    return True


@njit
def rk4_step(geom, g, fric, vs, ve, limits, lo, hi, q, qd, tau_cmd, h, substeps, tau, sat, tau_f):
    """One control period: saturate ``tau_cmd`` to ``+-limits`` into ``tau`` (``sat``
    flags the clipped joints), then ``substeps`` classic RK4 steps of ``h`` of
    ``A qdd + b + tau_f(qd) = tau`` with ``tau`` held; ``q`` and ``qd`` advance in
    place and ``tau_f`` gets the friction at the end.  After each RK4 step a joint
    found beyond its limits ``[lo, hi]`` (``-inf``/``inf``: none) is stopped there
    (:func:`joint_stop`).

    Returns 0 on success; nothing is changed and it returns 1 if ``tau_cmd`` is
    not finite, 2 if the integration diverged (a non-finite state) and 3 if the
    mass matrix was not positive definite.
    """
    n = q.shape[0]
    ts = np.empty(n)
    ss = np.empty(n, dtype=np.bool_)
    if not saturate(tau_cmd, limits, ts, ss):
        return 1
    vecs = np.empty((14, n))  # the stage states, slopes and friction, in one allocation
    qq, vv, q2, v2, q3, v3, q4, v4 = (
        vecs[0],
        vecs[1],
        vecs[2],
        vecs[3],
        vecs[4],
        vecs[5],
        vecs[6],
        vecs[7],
    )
    k1, k2, k3, k4, tf, net = vecs[8], vecs[9], vecs[10], vecs[11], vecs[12], vecs[13]
    qq[:] = q
    vv[:] = qd
    A = np.empty((n, n))
    work = np.empty((10, n + 1))
    for _ in range(substeps):
        ok = _accel(geom, g, fric, vs, ve, qq, vv, ts, tf, net, k1, A, work)
        for i in range(n):
            q2[i] = qq[i] + 0.5 * h * vv[i]
            v2[i] = vv[i] + 0.5 * h * k1[i]
        ok = ok and _accel(geom, g, fric, vs, ve, q2, v2, ts, tf, net, k2, A, work)
        for i in range(n):
            q3[i] = qq[i] + 0.5 * h * v2[i]
            v3[i] = vv[i] + 0.5 * h * k2[i]
        ok = ok and _accel(geom, g, fric, vs, ve, q3, v3, ts, tf, net, k3, A, work)
        for i in range(n):
            q4[i] = qq[i] + h * v3[i]
            v4[i] = vv[i] + h * k3[i]
        ok = ok and _accel(geom, g, fric, vs, ve, q4, v4, ts, tf, net, k4, A, work)
        if not ok:
            return 3
        for i in range(n):
            qq[i] += h / 6.0 * (vv[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
            vv[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for i in range(n):
            if qq[i] < lo[i] or qq[i] > hi[i]:
                joint_stop(geom, g, lo, hi, qq, vv, A, work)
                break
    for i in range(n):
        if not (math.isfinite(qq[i]) and math.isfinite(vv[i])):
            return 2
    for i in range(n):
        q[i] = qq[i]
        qd[i] = vv[i]
        tau[i] = ts[i]
        sat[i] = ss[i]
    friction_torques(fric, vs, ve, qd, tau_f)
    return 0


@njit
def _energy(geom, g, q, qd, A, work):
    """``T + V`` [J] of one state, ``A`` left holding the mass matrix at ``q``."""
    n = q.shape[0]
    dynamics(
        geom, g, q, qd, A, work[0, :n], work[1, :n], work[2, :n], work[3, :n],
        work[4], work[5], work[6, :n], work[7, :n], work[8, :n], work[9, :n],
    )  # fmt: skip
    cy = work[7, :n]
    e = 0.0
    for i in range(n):
        e += geom[1, i] * g * cy[i]
        for j in range(n):
            e += 0.5 * qd[i] * A[i, j] * qd[j]
    return e


@njit
def _project_out(Ainv, lo, hi, x, q, velocity):
    """Sequential projections in the kinetic-energy metric: for each joint ``i`` that
    violates its limit (a position beyond it, or, with ``velocity``, a rate pointing
    out of it from on it), ``x -= A^-1 e_i (v_i / (A^-1)_ii)`` with ``v_i`` the excess,
    which is what an impulse on joint ``i`` alone does; repeated until none violates.
    ``x`` is the positions ``q`` (then ``velocity`` is False) or the rates."""
    n = x.shape[0]
    for _sweep in range(20 * n):
        moved = False
        for i in range(n):
            if velocity:
                out = (q[i] <= lo[i] and x[i] < 0.0) or (q[i] >= hi[i] and x[i] > 0.0)
                excess = x[i]
            else:
                out = x[i] < lo[i] or x[i] > hi[i]
                excess = x[i] - (lo[i] if x[i] < lo[i] else hi[i])
            if out:
                lam = excess / Ainv[i, i]
                for j in range(n):
                    x[j] -= Ainv[j, i] * lam
                x[i] -= excess - Ainv[i, i] * lam  # exactly on the limit (or at rest)
                moved = True
        if not moved:
            return


@njit
def joint_stop(geom, g, lo, hi, q, qd, A, work):
    """The plant's hard joint stop: a perfectly inelastic (plastic) impact, applied
    after an integration step that ended with joints beyond their limits.

    1. The joints beyond their limits are put back on them by a displacement in the
       kinetic-energy metric, ``q -= A^-1 e_i (excess_i / (A^-1)_ii)``: the free
       joints move as the constrained system would (a joint resting on its stop lets
       the others fall along the constraint, not along the unconstrained motion).
    2. The rate of each joint on a limit and moving outward is removed by an impulse
       ``qd -= A^-1 e_i (qd_i / (A^-1)_ii)`` (the impulse a rigid stop exerts on that
       joint alone: a projection in the kinetic-energy metric, which never raises
       ``T``).  Both repeat until no joint violates its limit.
    3. If ``T + V`` is still above its value before the stop (the displacement can
       raise ``V`` by the work of the last fraction of a step), the rates are scaled
       down until it is not.  Whatever remains is clamped: no state is beyond a limit.

    A joint resting on its limit under a torque that pushes outward is stopped again
    after every step: the constrained motion in the limit of small steps (a Moreau-type
    time stepping).  ``A (N, N)`` and ``work (10, N+1)`` are scratch; ``q`` and ``qd``
    change in place.
    """
    n = q.shape[0]
    e_before = _energy(geom, g, q, qd, A, work)  # A: the mass matrix at q
    Ainv = np.empty((n, n))
    spd_inverse(A, Ainv)
    _project_out(Ainv, lo, hi, q, q, False)
    for i in range(n):
        q[i] = min(max(q[i], lo[i]), hi[i])
    _energy(geom, g, q, qd, A, work)
    spd_inverse(A, Ainv)  # the metric at the stopped pose
    _project_out(Ainv, lo, hi, qd, q, True)
    e_after = _energy(geom, g, q, qd, A, work)
    if e_after > e_before:
        rest = np.zeros(n)
        v_only = _energy(geom, g, q, rest, A, work)
        kinetic = e_after - v_only
        room = e_before - v_only
        scale = math.sqrt(room / kinetic) if room > 0.0 and kinetic > 0.0 else 0.0
        for j in range(n):
            qd[j] *= scale


@njit
def segment_parameter(px, py, x1, y1, x2, y2):
    """The parameter ``s`` of the projection of ``(px, py)`` on the line through
    ``p1 = (x1, y1)`` and ``p2 = (x2, y2)``: ``p1 + s a``, ``s = a.b / a.a`` with
    ``a = p2 - p1``, ``b = p - p1`` (not clamped: in [0, 1] on the segment)."""
    ax = x2 - x1
    ay = y2 - y1
    return (ax * (px - x1) + ay * (py - y1)) / (ax * ax + ay * ay)


@njit
def closest_point(px, py, seg, infinite):
    """Closest point ``(cx, cy)`` to ``(px, py)`` of the segment ``seg = [x1, y1, x2, y2]``
    (or of its line if ``infinite``), and whether it is an end point:
    ``c = p1 + clamp(s, 0, 1) (p2 - p1)`` with ``s`` of :func:`segment_parameter`."""
    ax = seg[2] - seg[0]
    ay = seg[3] - seg[1]
    s = segment_parameter(px, py, seg[0], seg[1], seg[2], seg[3])
    if infinite or (0.0 < s < 1.0):
        return seg[0] + s * ax, seg[1] + s * ay, False
    if s <= 0.0:
        return seg[0], seg[1], True
    return seg[2], seg[3], True
