"""A spatial arm's obstacles, the solids of :class:`arm_sim.world.Obstacles`: their
parameters (spheres, capsules, boxes), how they are drawn, and the clearance of a capsule
to them computed plainly (a golden-section search along the capsule's axis: independent of
the controller's closed-form rows).  Numpy only."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from arm_msgs_py.paramspec import ParamError

__all__ = [
    "SPATIAL_SHAPES",
    "capsule_clearances",
    "parse_shapes",
    "point_segment_distance",
    "primitives",
]

# the 3D shapes: parameter, numbers per shape, their meaning
SPATIAL_SHAPES = {
    "spheres": (4, "x y z r"),
    "capsules": (7, "x1 y1 z1 x2 y2 z2 r"),
    "boxes": (6, "cx cy cz sx sy sz"),
}


def parse_shapes(kind: str, flat: Sequence[float]) -> np.ndarray:
    """``(k, width)`` shapes of ``obstacles.<kind>`` (spheres, capsules, boxes), checked:
    ParamError with the reason."""
    width, fields = SPATIAL_SHAPES[kind]
    name = f"obstacles.{kind}"
    arr = np.asarray(list(flat), dtype=float)
    if arr.ndim != 1 or arr.size % width != 0:
        raise ParamError(
            f"{name}: expected a flat list of {width} numbers per shape ({fields}), got "
            f"{arr.size} numbers"
        )
    if not np.all(np.isfinite(arr)):
        raise ParamError(f"{name}: values must be finite")
    shapes = arr.reshape(-1, width)
    if kind == "boxes":
        bad = np.flatnonzero(np.any(shapes[:, 3:] <= 0.0, axis=1))
        what = "sizes must be > 0"
    else:
        bad = np.flatnonzero(shapes[:, -1] <= 0.0)
        what = "radius must be > 0"
    if bad.size:
        raise ParamError(f"{name}: shape(s) {bad.tolist()}: {what} [m]")
    if kind == "capsules":
        flat_ends = np.flatnonzero(np.all(shapes[:, :3] == shapes[:, 3:6], axis=1))
        if flat_ends.size:
            raise ParamError(
                f"{name}: capsule(s) {flat_ends.tolist()} have equal end points: declare a "
                "sphere (obstacles.spheres) instead"
            )
    return shapes


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points p to segments a-b (broadcast over leading axes)."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def _point_box(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance of points p to an axis-aligned box (0 inside)."""
    return np.linalg.norm(p - np.clip(p, lo, hi), axis=-1)


def _min_along(a: np.ndarray, b: np.ndarray, dist, iters: int = 80) -> np.ndarray:
    """The least ``dist(a + t (b - a))`` over ``t`` in [0, 1], for a distance convex in
    the point (to a convex set): a golden-section search on every segment at once."""
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    lo, hi = np.zeros(a.shape[:-1]), np.ones(a.shape[:-1])
    for _ in range(iters):
        t1, t2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1 = dist(a + t1[..., None] * (b - a))
        f2 = dist(a + t2[..., None] * (b - a))
        left = f1 <= f2
        hi = np.where(left, t2, hi)
        lo = np.where(left, lo, t1)
    ends = np.minimum(dist(a), dist(b))
    return np.minimum(dist(a + (0.5 * (lo + hi))[..., None] * (b - a)), ends)


def primitives(world, floor_size: float = 2.0) -> list[tuple]:
    """The 3D obstacles as drawn (:func:`arm_msgs_py.convert.solid_markers`): each
    shape, then each grown by the safety distance (its band); the floor as a thin
    slab of ``floor_size`` [m] square under its plane."""
    out = []
    for band in (False, True):
        g = world.safety_distance if band else 0.0
        out += [("sphere", s[:3], s[3] + g, band) for s in world.spheres]
        out += [("capsule", c[:3], c[3:6], c[6] + g, band) for c in world.capsules]
        out += [("box", b[:3], b[3:] + 2.0 * g, band) for b in world.boxes]
        if world.floor:
            top = world.floor_z + g
            out.append(("box", (0.0, 0.0, top - 0.005), (floor_size, floor_size, 0.01), band))
    return out


def capsule_clearances(world, a: np.ndarray, b: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """``(K, m, k)``: the clearance between each of ``m`` capsules (axis ``a -> b``,
    ``(K, m, 3)``, radii ``(m,)``) and each 3D obstacle (in the order of :meth:`arm_sim.world.Obstacles.solid_names`),
    surface to surface [m], negative where they overlap.  Plain numpy, by a method of
    its own (a golden-section search along the axis), independent of the controller's
    closed-form kernel."""
    a = np.asarray(a, dtype=float).reshape(-1, np.shape(a)[-2], 3)
    b = np.asarray(b, dtype=float).reshape(a.shape)
    rad = np.asarray(radius, dtype=float).reshape(1, -1)
    cols = []
    for c in world.spheres:
        cols.append(_min_along(a, b, lambda p, c=c: np.linalg.norm(p - c[:3], axis=-1)) - c[3])
    for c in world.capsules:
        cols.append(
            _min_along(a, b, lambda p, c=c: point_segment_distance(p, c[:3], c[3:6])) - c[6]
        )
    for c in world.boxes:
        lo, hi = c[:3] - 0.5 * c[3:], c[:3] + 0.5 * c[3:]
        cols.append(_min_along(a, b, lambda p, lo=lo, hi=hi: _point_box(p, lo, hi)))
    if world.floor:
        cols.append(np.minimum(a[..., 2], b[..., 2]) - world.floor_z)
    if not cols:
        return np.zeros((*a.shape[:2], 0))
    return np.stack(cols, axis=-1) - rad[..., None]
