"""Planar segment geometry: the projection parameter and the closest point of a segment."""

from __future__ import annotations

from arm_sim import jit
from arm_sim.jit import njit

jit.register(__file__)  # cached under the key of its sources and of the kernels it imports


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


@njit
def place_segments(H, which, a_loc, b_loc, a, b):
    """Segments fixed in bodies, into the world: ``a[k] = R p + t`` with ``(R, t)`` the
    homogeneous placement ``H[which[k]]`` (4, 4) of the body that carries segment ``k``
    (its end points ``a_loc[k]``, ``b_loc[k]`` in that body's frame)."""
    for k in range(a_loc.shape[0]):
        h = which[k]
        for i in range(3):
            a[k, i] = (H[h, i, 0] * a_loc[k, 0] + H[h, i, 1] * a_loc[k, 1]
                       + H[h, i, 2] * a_loc[k, 2] + H[h, i, 3])  # fmt: skip
            b[k, i] = (H[h, i, 0] * b_loc[k, 0] + H[h, i, 1] * b_loc[k, 1]
                       + H[h, i, 2] * b_loc[k, 2] + H[h, i, 3])  # fmt: skip
