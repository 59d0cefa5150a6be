"""Integration of the arm: forward dynamics, friction, torque saturation, the RK4 step
and the joint stops."""

from __future__ import annotations

import math

import numpy as np

from arm_sim import jit
from arm_sim.jit import njit
from arm_sim.kernels.dynamics import dynamics
from arm_sim.kernels.linalg import cholesky_solve, spd_inverse

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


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
