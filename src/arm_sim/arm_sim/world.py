"""World state: the obstacles, declared once and read by every node that needs them.

A planar arm's obstacles are line segments ``p1 -> p2`` in the plane, given as the
parameter ``obstacles.segments`` (flat, ``x1 y1 x2 y2`` per segment [m]) with
``obstacles.infinite_lines`` (the assignment's unclamped line through p1, p2).  A spatial
arm's are solids in 3D: ``obstacles.spheres`` (``x y z r`` each), ``obstacles.capsules``
(``x1 y1 z1 x2 y2 z2 r``: a segment with a radius), ``obstacles.boxes`` (``cx cy cz sx sy
sz``: centre and full sizes, axis aligned) and a table top, the half-space below
``obstacles.floor_z`` (with ``obstacles.floor: true``).  Both keep the safety distance
``obstacles.safety_distance`` (beta [m]) from the arm's links.  In a scenario file they
live in the ``/**`` section, which ROS applies to every node: the simulator draws them,
the controller avoids them, and analysis measures the clearance, all from one
declaration.

The geometry is pure numpy: the closest point of a segment
``p_proj = p1 + clamp(a.b / a.a, 0, 1) a`` with ``a = p2 - p1``, ``b = p - p1``
(the assignment's ``p1 + a a^T b / a^T a``, clamped), distances, and the outline of
the safety band (a capsule around each segment).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from arm_msgs_py.paramspec import ParamError, ParamSpec, check_params
from arm_sim import kernels
from arm_sim.solids import (
    SPATIAL_SHAPES,
    capsule_clearances,
    parse_shapes,
    point_segment_distance,
    primitives,
)

__all__ = [
    "SPATIAL_SHAPES",
    "OBSTACLE_RADIUS",
    "WORLD_PARAMS",
    "Obstacles",
    "closest_point",
    "parse_segments",
    "safety_band_outline",
]

OBSTACLE_RADIUS = 0.01  # [m]: half the thickness of an obstacle (obstacles.radius)
WORLD_PARAMS = (
    ParamSpec(
        "obstacles.segments",
        "double_array",
        [],
        "obstacle segments, flat: x1 y1 x2 y2 per segment [m] (world state: set once, under /**)",
        read_only=True,
    ),
    ParamSpec(
        "obstacles.safety_distance",
        "double",
        0.1,
        "beta: the arm stays at least this far from every obstacle [m]",
        low=1e-4,
        high=10.0,
        read_only=True,
    ),
    ParamSpec(
        "obstacles.radius",
        "double",
        OBSTACLE_RADIUS,
        "half the thickness of each obstacle: the radius of the capsule the MuJoCo engine "
        "collides the links with [m] (the controller keeps centre lines safety_distance apart)",
        low=1e-4,
        high=1.0,
        read_only=True,
    ),
    ParamSpec(
        "obstacles.spheres",
        "double_array",
        [],
        "a spatial arm's spherical obstacles, flat: x y z r per sphere [m]",
        read_only=True,
    ),
    ParamSpec(
        "obstacles.capsules",
        "double_array",
        [],
        "a spatial arm's capsule obstacles (a segment with a radius: a post, a bar), flat: "
        "x1 y1 z1 x2 y2 z2 r per capsule [m]",
        read_only=True,
    ),
    ParamSpec(
        "obstacles.boxes",
        "double_array",
        [],
        "a spatial arm's box obstacles, axis aligned, flat: cx cy cz sx sy sz per box (the "
        "centre and the full sizes) [m]",
        read_only=True,
    ),
    ParamSpec(
        "obstacles.floor",
        "bool",
        False,
        "a spatial arm's table top: the half-space below obstacles.floor_z is an obstacle",
        read_only=True,
    ),
    ParamSpec(
        "obstacles.floor_z",
        "double",
        0.0,
        "the height of the table top (with obstacles.floor) [m]",
        read_only=True,
    ),
    ParamSpec(
        "obstacles.infinite_lines",
        "bool",
        False,
        "treat each segment as the infinite line through it (the assignment's form)",
        read_only=True,
    ),
)
WORLD_NAMES = frozenset(s.name for s in WORLD_PARAMS)


def parse_segments(flat: Sequence[float]) -> np.ndarray:
    """``(k, 4)`` segments from the flat parameter ``obstacles.segments`` (x1 y1 x2 y2 ...)."""
    arr = np.asarray(list(flat), dtype=float)
    if arr.ndim != 1 or arr.size % 4 != 0:
        raise ParamError(
            f"obstacles.segments: expected a flat list of 4 numbers per segment (x1 y1 x2 y2), got {arr.size} numbers"
        )
    if not np.all(np.isfinite(arr)):
        raise ParamError("obstacles.segments: values must be finite")
    segs = arr.reshape(-1, 4)
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    if np.any(lengths <= 1e-9):
        raise ParamError(
            f"obstacles.segments: segment(s) {np.flatnonzero(lengths <= 1e-9).tolist()} have equal end points"
        )
    return segs


def closest_point(
    p: np.ndarray, seg: np.ndarray, infinite: bool = False
) -> tuple[np.ndarray, bool]:
    """Closest point of the segment (or its line) to ``p``, and whether it is an end point
    (:func:`arm_sim.kernels.closest_point`)."""
    cx, cy, at_end = kernels.closest_point(
        float(p[0]), float(p[1]), np.asarray(seg, dtype=float), bool(infinite)
    )
    return np.array([cx, cy]), bool(at_end)


def safety_band_outline(
    seg: np.ndarray, beta: float, infinite: bool, points: int = 16
) -> list[tuple[float, float]]:
    """The closed outline at distance beta around a segment (a capsule), or, for an
    infinite line, the two parallel lines (4 points: two pieces)."""
    p1, p2 = seg[:2], seg[2:]
    a = (p2 - p1) / np.linalg.norm(p2 - p1)
    nrm = np.array([-a[1], a[0]])
    if infinite:
        ext = 10.0 * a
        return [
            tuple(p1 - ext + beta * nrm),
            tuple(p2 + ext + beta * nrm),
            tuple(p2 + ext - beta * nrm),
            tuple(p1 - ext - beta * nrm),
        ]
    base = math.atan2(nrm[1], nrm[0])
    out = []
    for i in range(points + 1):  # around p2, from +n to -n
        ang = base - math.pi * i / points
        out.append(tuple(p2 + beta * np.array([math.cos(ang), math.sin(ang)])))
    for i in range(points + 1):  # around p1, from -n to +n
        ang = base + math.pi - math.pi * i / points
        out.append(tuple(p1 + beta * np.array([math.cos(ang), math.sin(ang)])))
    out.append(out[0])
    return out


def _crossing(a: np.ndarray, b: np.ndarray, c: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Whether segments a-b cross c-e (proper crossings, broadcast)."""

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    return (orient(a, b, c) * orient(a, b, e) < 0) & (orient(c, e, a) * orient(c, e, b) < 0)


_NONE = {kind: np.zeros((0, width)) for kind, (width, _) in SPATIAL_SHAPES.items()}


@dataclass(frozen=True)
class Obstacles:
    """The obstacles of the world (module doc): a planar arm's ``segments`` (k, 4) [m]
    and ``infinite_lines``, or a spatial arm's ``spheres`` (k, 4), ``capsules`` (k, 7),
    ``boxes`` (k, 6) and ``floor`` at ``floor_z``; ``safety_distance`` beta [m]."""

    segments: np.ndarray
    safety_distance: float = 0.1
    infinite_lines: bool = False
    radius: float = 0.01  # [m], the contact shape's (the MuJoCo engine's)
    spheres: np.ndarray = field(default_factory=lambda: _NONE["spheres"])
    capsules: np.ndarray = field(default_factory=lambda: _NONE["capsules"])
    boxes: np.ndarray = field(default_factory=lambda: _NONE["boxes"])
    floor: bool = False
    floor_z: float = 0.0

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> Obstacles:
        """From the ``obstacles.*`` parameters (defaults where absent); ParamError if bad."""
        v = check_params(WORLD_PARAMS, {k: p[k] for k in WORLD_NAMES if k in p})
        segs = parse_segments(v["obstacles.segments"])
        shapes = {kind: parse_shapes(kind, v[f"obstacles.{kind}"]) for kind in SPATIAL_SHAPES}
        world = cls(
            segs,
            float(v["obstacles.safety_distance"]),
            bool(v["obstacles.infinite_lines"]),
            float(v["obstacles.radius"]),
            floor=bool(v["obstacles.floor"]),
            floor_z=float(v["obstacles.floor_z"]),
            **shapes,
        )
        if len(segs) and world.solids:
            raise ParamError(
                "obstacles: segments are a planar arm's obstacles, spheres, capsules, boxes "
                "and the floor a spatial arm's: declare the ones of your arm only"
            )
        return world

    def __len__(self) -> int:
        return len(self.segments) + self.solids

    @property
    def solids(self) -> int:
        """How many 3D obstacles (spheres, capsules, boxes, the floor) there are."""
        return len(self.spheres) + len(self.capsules) + len(self.boxes) + int(self.floor)

    def check_arm(self, spatial: bool, arm: str = "the arm") -> None:
        """ParamError if the obstacles are not the kind ``arm`` can have: segments in the
        plane for a planar arm, solids in 3D for a spatial one."""
        if spatial and len(self.segments):
            raise ParamError(
                "obstacles.segments: line segments in the x-y plane are a planar arm's "
                f"obstacles; {arm} is spatial: give it obstacles.spheres, capsules, boxes "
                "or floor (and obstacles.segments: [])"
            )
        if not spatial and self.solids:
            raise ParamError(
                f"obstacles: spheres, capsules, boxes and the floor are a spatial arm's "
                f"obstacles; {arm} is planar: give it obstacles.segments (x1 y1 x2 y2 each)"
            )

    def solid_names(self) -> tuple[str, ...]:
        """The 3D obstacles' names, in the order of their rows: sphere1.., capsule1..,
        box1.., floor."""
        return (
            *(f"sphere{i + 1}" for i in range(len(self.spheres))),
            *(f"capsule{i + 1}" for i in range(len(self.capsules))),
            *(f"box{i + 1}" for i in range(len(self.boxes))),
            *(("floor",) if self.floor else ()),
        )

    def primitives(self, floor_size: float = 2.0) -> list[tuple]:
        """The 3D obstacles as drawn, with their bands (:func:`arm_sim.solids.primitives`)."""
        return primitives(self, floor_size)

    def capsule_distances(self, a: np.ndarray, b: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """``(K, m, k)``: the clearance of each of ``m`` capsules (axes ``a -> b`` ``(K, m,
        3)``, radii ``(m,)``) to each 3D obstacle, surface to surface [m]
        (:func:`arm_sim.solids.capsule_clearances`, independent of the controller's)."""
        return capsule_clearances(self, a, b, radius)

    def distances(self, points: np.ndarray) -> np.ndarray:
        """(K, k) distance of each point (K, 2) to each obstacle [m]."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        return np.array(
            [
                [
                    float(np.linalg.norm(p - closest_point(p, seg, self.infinite_lines)[0]))
                    for seg in self.segments
                ]
                for p in pts
            ]
        ).reshape(len(pts), len(self.segments))

    def link_distances(self, joints: np.ndarray) -> np.ndarray:
        """(K, N, k) the distance of each link to each obstacle [m], from the joint
        positions ``joints`` (K, N+1, 2) (base, joints, end effector): the least
        distance between the link segment and the obstacle segment (or line), 0 where
        they cross.  Plain numpy, independent of the controller's kernels."""
        P = np.asarray(joints, dtype=float)
        P = P.reshape(-1, P.shape[-2], 2)
        a, b = P[:, :-1], P[:, 1:]  # (K, N, 2) link ends
        out = np.empty((P.shape[0], P.shape[1] - 1, len(self.segments)))
        for i, seg in enumerate(self.segments):
            c, e = seg[:2], seg[2:]
            if self.infinite_lines:
                nrm = np.array([e[1] - c[1], c[0] - e[0]]) / np.linalg.norm(e - c)
                da, db = (a - c) @ nrm, (b - c) @ nrm
                d = np.minimum(np.abs(da), np.abs(db))
                d[np.sign(da) * np.sign(db) <= 0] = 0.0
            else:
                d = np.minimum.reduce(
                    [
                        point_segment_distance(a, c, e),
                        point_segment_distance(b, c, e),
                        point_segment_distance(c, a, b),
                        point_segment_distance(e, a, b),
                    ]
                )
                d[_crossing(a, b, c, e)] = 0.0
            out[:, :, i] = d
        return out

    def drawn_lines(self) -> np.ndarray:
        """(k, 2, 2) the obstacles as drawn: each segment, or a long piece of its line."""
        out = []
        for seg in self.segments:
            p1, p2 = seg[:2], seg[2:]
            if self.infinite_lines:
                d = (p2 - p1) / np.linalg.norm(p2 - p1) * 10.0
                p1, p2 = p1 - d, p2 + d
            out.append((p1, p2))
        return np.array(out, dtype=float).reshape(-1, 2, 2)

    def band_lines(self) -> np.ndarray:
        """(j, 2, 2) the safety band as line pieces (capsule outlines or parallel lines)."""
        out = []
        for seg in self.segments:
            outline = safety_band_outline(seg, self.safety_distance, self.infinite_lines)
            if self.infinite_lines:
                out += [(outline[0], outline[1]), (outline[2], outline[3])]
            else:
                out += list(zip(outline[:-1], outline[1:]))
        return np.array(out, dtype=float).reshape(-1, 2, 2)
