"""The barrier rows of a spatial arm's link capsules against 3D obstacles
(:class:`arm_control.tasks.spatial_obstacle.SpatialObstacleTask`; the formulas are here).

For a link capsule (axis ``p(s) = a + s u``, ``s`` in [0, L], radius ``r_l``, fixed in the
body of joint ``j``) and an obstacle (a sphere, a capsule, an axis-aligned box, the floor),
the closest pair is the axis point ``p = p(s*)`` and the obstacle point ``y`` (on the
sphere's centre, the obstacle capsule's axis, the box, the floor's plane), ``w = p - y``,
and the clearance ``d = |w| - r_l - r_o`` along ``n = w / |w|``.  The body moves with the
twist ``(v0, omega) = S[:, :j+1] qd`` and, at ``qdd = 0``, the spatial acceleration
``(a0, alpha) = dS[:, :j+1] qd`` (world convention: taken at the world's origin), so its
material point at ``p`` has the velocity ``v_m = v0 + omega x p``, the acceleration
``a_m = a0 + alpha x p + omega x v_m`` and the Jacobian columns ``S_lin,i + S_ang,i x p``
(``i <= j``; 0 beyond):

* ``J_d = n^T J_p`` and ``d-dot = n . v_m`` (the closest points slide, but only across
  ``n``: the conditions that make them closest);
* ``J-dot qd`` of ``d`` is ``d-ddot`` at ``qdd = 0``:
  ``(v_m^T (I - n n^T) w-dot) / |w| + n . a_m + s-dot n . (omega x u)``, with
  ``w-dot = v_m + u s-dot - y-dot``, and ``s-dot``, ``y-dot`` from keeping the closest
  pair's conditions: ``s-dot = 0`` at an end of the axis; against a point (a sphere's
  centre, a capsule's end, a box's corner) ``y-dot = 0`` and, inside the axis,
  ``s-dot = -(v_m . u) - w . (omega x u)``; against a line of direction ``e`` (inside a
  capsule's axis, a box's edge) ``y-dot = e sigma-dot`` with
  ``sigma-dot = v_m . e + c s-dot``, ``c = u . e``, and inside the axis
  ``s-dot = (-(v_m . u) - w . (omega x u) + c v_m . e) / (1 - c^2)``; against a plane (a
  box's face, the floor) ``n`` is fixed and ``J-dot qd = n . a_m``.

Each is checked against finite differences (tests/test_spatial_obstacles.py).  The
barrier is the planar one's: ``d-ddot >= -kd d-dot - kp (d - d_b)``.
"""

from __future__ import annotations

import math

import numpy as np

from arm_control.kernels.layout import ACC, ERR, JDQ, H
from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)

POINT = 0  # the obstacle's closest point is fixed: a sphere's centre, an end, a corner
LINE = 1  # it slides along a line: a capsule's axis, a box's edge
PLANE = 2  # it slides in a plane: a box's face, the floor (n is fixed)
EPS = 1e-12


@njit
def _clamp(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


@njit
def _segment_box(ax, ay, az, ux, uy, uz, L, lo, hi):
    """The ``s`` in [0, L] where the axis ``a + s u`` comes closest to the box [lo, hi]:
    the squared distance is convex and quadratic between the points where the axis crosses
    a face's plane; each piece's minimum, the least of them.  Where the axis runs inside
    the box, the ``s`` of its deepest point (the greatest distance to the nearest face:
    concave and piecewise linear, so at an end of the inside stretch or where two faces
    are equally near)."""
    a = (ax, ay, az)
    u = (ux, uy, uz)
    cuts = np.empty(8)
    k = 0
    cuts[k] = 0.0
    k += 1
    cuts[k] = L
    k += 1
    for i in range(3):
        if abs(u[i]) > EPS:
            for bound in (lo[i], hi[i]):
                t = (bound - a[i]) / u[i]
                if 0.0 < t < L:
                    cuts[k] = t
                    k += 1
    c = np.sort(cuts[:k])
    best = math.inf
    best_s = 0.0
    s_in = math.inf  # the inside stretch [s_in, s_out]
    s_out = -math.inf
    for m in range(k - 1):
        s0 = c[m]
        s1 = c[m + 1]
        mid = 0.5 * (s0 + s1)
        num = 0.0
        den = 0.0
        for i in range(3):
            x = a[i] + mid * u[i]
            if x < lo[i]:
                num += (a[i] - lo[i]) * u[i]
                den += u[i] * u[i]
            elif x > hi[i]:
                num += (a[i] - hi[i]) * u[i]
                den += u[i] * u[i]
        if den <= EPS:  # inside on this piece
            s_in = min(s_in, s0)
            s_out = max(s_out, s1)
        s = _clamp(-num / den, s0, s1) if den > EPS else mid
        f = _box_gap2(a, u, s, lo, hi)
        if f < best:
            best = f
            best_s = s
    if L == 0.0 or best > 0.0:
        return best_s
    if s_in > s_out:  # touching only at a point
        return best_s
    # the deepest point of the inside stretch: the candidates, the greatest depth
    top = -math.inf
    best_s = s_in
    for e in range(2):
        s = s_in if e == 0 else s_out
        g = _box_depth(a, u, s, lo, hi)
        if g > top:
            top = g
            best_s = s
    for f1 in range(6):
        for f2 in range(f1 + 1, 6):
            i1 = f1 // 2
            i2 = f2 // 2
            # depth to face f: (a_i + s u_i - lo_i) or (hi_i - a_i - s u_i)
            al1 = a[i1] - lo[i1] if f1 % 2 == 0 else hi[i1] - a[i1]
            be1 = u[i1] if f1 % 2 == 0 else -u[i1]
            al2 = a[i2] - lo[i2] if f2 % 2 == 0 else hi[i2] - a[i2]
            be2 = u[i2] if f2 % 2 == 0 else -u[i2]
            if abs(be1 - be2) <= EPS:
                continue
            s = (al2 - al1) / (be1 - be2)
            if s_in < s < s_out:
                g = _box_depth(a, u, s, lo, hi)
                if g > top:
                    top = g
                    best_s = s
    return best_s


@njit
def _box_gap2(a, u, s, lo, hi):
    """The squared distance of the axis point ``s`` to the box (0 inside)."""
    f = 0.0
    for i in range(3):
        x = a[i] + s * u[i]
        e = lo[i] - x if x < lo[i] else (x - hi[i] if x > hi[i] else 0.0)
        f += e * e
    return f


@njit
def _box_depth(a, u, s, lo, hi):
    """How deep the axis point ``s`` is inside the box: its distance to the nearest face
    (negative outside)."""
    g = math.inf
    for i in range(3):
        x = a[i] + s * u[i]
        g = min(g, x - lo[i], hi[i] - x)
    return g


@njit
def _segment_segment(ax, ay, az, ux, uy, uz, L, cx, cy, cz, ex, ey, ez, Lc):
    """Closest points of the axis ``a + s u`` (s in [0, L]) and the segment ``c + t e``
    (t in [0, Lc]), both ``u``, ``e`` unit: ``(s, t)`` (Ericson's clamped solution)."""
    rx = ax - cx
    ry = ay - cy
    rz = az - cz
    b = ux * ex + uy * ey + uz * ez
    cdot = ux * rx + uy * ry + uz * rz
    f = ex * rx + ey * ry + ez * rz
    denom = 1.0 - b * b
    s = _clamp((b * f - cdot) / denom, 0.0, L) if denom > 1e-12 and L > 0.0 else 0.0
    t = b * s + f
    if t < 0.0:
        t = 0.0
        s = _clamp(-cdot, 0.0, L)
    elif t > Lc:
        t = Lc
        s = _clamp(b * Lc - cdot, 0.0, L)
    return s, t


@njit
def _row(j, ax, ay, az, ux, uy, uz, L, s, inside, yx, yy, yz, kind, ex, ey, ez,
         rad, S, dS, d_b, kp, kd, qd, out, r):  # fmt: skip
    """Row ``r``: the pair of the axis point ``s`` (``inside`` the axis or at an end) and
    the obstacle point ``y`` of feature ``kind`` (direction ``e``: a LINE's, or a PLANE's
    outward normal), clearance ``|w| - rad`` (the module doc's formulas)."""
    n = qd.shape[0]
    px = ax + s * ux
    py = ay + s * uy
    pz = az + s * uz
    # the body's twist and spatial acceleration (qdd = 0), at the world's origin
    v0x = v0y = v0z = wx0 = wy0 = wz0 = 0.0
    a0x = a0y = a0z = alx = aly = alz = 0.0
    for c in range(j + 1):
        v0x += S[0, c] * qd[c]
        v0y += S[1, c] * qd[c]
        v0z += S[2, c] * qd[c]
        wx0 += S[3, c] * qd[c]
        wy0 += S[4, c] * qd[c]
        wz0 += S[5, c] * qd[c]
        a0x += dS[0, c] * qd[c]
        a0y += dS[1, c] * qd[c]
        a0z += dS[2, c] * qd[c]
        alx += dS[3, c] * qd[c]
        aly += dS[4, c] * qd[c]
        alz += dS[5, c] * qd[c]
    # the material point's velocity and acceleration
    vmx = v0x + wy0 * pz - wz0 * py
    vmy = v0y + wz0 * px - wx0 * pz
    vmz = v0z + wx0 * py - wy0 * px
    amx = a0x + (aly * pz - alz * py) + (wy0 * vmz - wz0 * vmy)
    amy = a0y + (alz * px - alx * pz) + (wz0 * vmx - wx0 * vmz)
    amz = a0z + (alx * py - aly * px) + (wx0 * vmy - wy0 * vmx)
    if kind == PLANE:
        nx, ny, nz = ex, ey, ez
        dist = nx * (px - yx) + ny * (py - yy) + nz * (pz - yz)  # signed
    else:
        wx = px - yx
        wy = py - yy
        wz = pz - yz
        dist = math.sqrt(wx * wx + wy * wy + wz * wz)
        if dist > EPS:
            nx, ny, nz = wx / dist, wy / dist, wz / dist
        else:  # on the obstacle's axis or centre: push up
            nx, ny, nz = 0.0, 0.0, 1.0
    # J_d = n^T J_p: column c is n . (S_lin,c + S_ang,c x p) for c <= j
    dd = 0.0
    for c in range(n):
        if c > j:
            out[r, c] = 0.0
            continue
        jx = S[0, c] + S[4, c] * pz - S[5, c] * py
        jy = S[1, c] + S[5, c] * px - S[3, c] * pz
        jz = S[2, c] + S[3, c] * py - S[4, c] * px
        Jc = nx * jx + ny * jy + nz * jz
        out[r, c] = Jc
        dd += Jc * qd[c]
    drift = nx * amx + ny * amy + nz * amz
    if kind != PLANE and dist > EPS:
        wx = px - yx
        wy = py - yy
        wz = pz - yz
        oux = wy0 * uz - wz0 * uy  # omega x u
        ouy = wz0 * ux - wx0 * uz
        ouz = wx0 * uy - wy0 * ux
        vu = vmx * ux + vmy * uy + vmz * uz
        wou = wx * oux + wy * ouy + wz * ouz
        sdot = 0.0
        ydx = 0.0
        ydy = 0.0
        ydz = 0.0
        if kind == POINT:
            if inside:
                sdot = -vu - wou
        else:  # LINE
            cu = ux * ex + uy * ey + uz * ez
            ve = vmx * ex + vmy * ey + vmz * ez
            if inside and 1.0 - cu * cu > 1e-9:
                sdot = (-vu - wou + cu * ve) / (1.0 - cu * cu)
            sig = ve + cu * sdot
            ydx = ex * sig
            ydy = ey * sig
            ydz = ez * sig
        wdx = vmx + ux * sdot - ydx
        wdy = vmy + uy * sdot - ydy
        wdz = vmz + uz * sdot - ydz
        nv = nx * vmx + ny * vmy + nz * vmz
        nw = nx * wdx + ny * wdy + nz * wdz
        drift += (vmx * wdx + vmy * wdy + vmz * wdz - nv * nw) / dist
        drift += sdot * (nx * oux + ny * ouy + nz * ouz)
    clearance = dist - rad
    out[r, n + JDQ] = drift
    out[r, n + ACC] = -kd * dd - kp * (clearance - d_b)
    out[r, n + ERR] = d_b - clearance
    out[r, n + H] = 0.0


@njit
def spatial_obstacle_rows(A, B, radius, joint, S, dS, spheres, capsules,
                          boxes, floor, floor_z, d_b, kp, kd, qd, out):  # fmt: skip
    """Every link capsule against every obstacle, in that order (capsule-major; the
    obstacles as :meth:`arm_sim.world.Obstacles.solid_names` lists them): one barrier row
    each, ``J_d qdd + J-dot qd >= -kd d-dot - kp (d - d_b)``."""
    r = 0
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(A.shape[0]):
        j = joint[k]
        ax, ay, az = A[k, 0], A[k, 1], A[k, 2]
        ux = B[k, 0] - ax
        uy = B[k, 1] - ay
        uz = B[k, 2] - az
        L = math.sqrt(ux * ux + uy * uy + uz * uz)
        if L > EPS:
            ux /= L
            uy /= L
            uz /= L
        else:
            L = 0.0
            ux, uy, uz = 1.0, 0.0, 0.0
        rl = radius[k]
        for i in range(spheres.shape[0]):
            cx, cy, cz = spheres[i, 0], spheres[i, 1], spheres[i, 2]
            s = _clamp((cx - ax) * ux + (cy - ay) * uy + (cz - az) * uz, 0.0, L)
            inside = EPS < s < L - EPS
            _row(j, ax, ay, az, ux, uy, uz, L, s, inside, cx, cy, cz, POINT, 0.0, 0.0, 0.0,
                 rl + spheres[i, 3], S, dS, d_b, kp, kd, qd, out, r)  # fmt: skip
            r += 1
        for i in range(capsules.shape[0]):
            cx, cy, cz = capsules[i, 0], capsules[i, 1], capsules[i, 2]
            ex = capsules[i, 3] - cx
            ey = capsules[i, 4] - cy
            ez = capsules[i, 5] - cz
            Lc = math.sqrt(ex * ex + ey * ey + ez * ez)
            ex /= Lc
            ey /= Lc
            ez /= Lc
            s, t = _segment_segment(ax, ay, az, ux, uy, uz, L, cx, cy, cz, ex, ey, ez, Lc)
            inside = EPS < s < L - EPS
            kind = LINE if EPS < t < Lc - EPS else POINT
            _row(j, ax, ay, az, ux, uy, uz, L, s, inside, cx + t * ex, cy + t * ey,
                 cz + t * ez, kind, ex, ey, ez, rl + capsules[i, 6], S, dS,
                 d_b, kp, kd, qd, out, r)  # fmt: skip
            r += 1
        for i in range(boxes.shape[0]):
            for m in range(3):
                lo[m] = boxes[i, m] - 0.5 * boxes[i, 3 + m]
                hi[m] = boxes[i, m] + 0.5 * boxes[i, 3 + m]
            s = _segment_box(ax, ay, az, ux, uy, uz, L, lo, hi)
            inside = EPS < s < L - EPS
            p = (ax + s * ux, ay + s * uy, az + s * uz)
            y = np.empty(3)
            free = -1
            outside = 0
            for m in range(3):
                y[m] = _clamp(p[m], lo[m], hi[m])
                if abs(p[m] - y[m]) > EPS:
                    outside += 1
                else:
                    free = m
            e = np.zeros(3)
            if outside == 3:
                kind = POINT
            elif outside == 2:
                kind = LINE
                e[free] = 1.0
            elif outside == 1:
                kind = PLANE
                for m in range(3):
                    if abs(p[m] - y[m]) > EPS:
                        e[m] = 1.0 if p[m] > y[m] else -1.0
            else:  # inside the box: out through the nearest face (a negative clearance)
                kind = PLANE
                best = math.inf
                for m in range(3):
                    if p[m] - lo[m] < best:
                        best = p[m] - lo[m]
                        e[:] = 0.0
                        e[m] = -1.0
                        for q in range(3):
                            y[q] = p[q]
                        y[m] = lo[m]
                    if hi[m] - p[m] < best:
                        best = hi[m] - p[m]
                        e[:] = 0.0
                        e[m] = 1.0
                        for q in range(3):
                            y[q] = p[q]
                        y[m] = hi[m]
            _row(j, ax, ay, az, ux, uy, uz, L, s, inside, y[0], y[1], y[2], kind, e[0],
                 e[1], e[2], rl, S, dS, d_b, kp, kd, qd, out, r)  # fmt: skip
            r += 1
        if floor:
            s = 0.0 if az <= az + L * uz else L  # the lower end
            _row(j, ax, ay, az, ux, uy, uz, L, s, False, ax + s * ux, ay + s * uy,
                 floor_z, PLANE, 0.0, 0.0, 1.0, rl, S, dS, d_b, kp, kd, qd,
                 out, r)  # fmt: skip
            r += 1
