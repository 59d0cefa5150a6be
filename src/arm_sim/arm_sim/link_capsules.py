"""Each moving link of a URDF as a capsule: the collision geometry the obstacle rows use.

A capsule is a segment ``a -> b`` fixed in a body, with a radius: every point within
``radius`` of the segment.  It is fitted to the link's ``<collision>`` geometry
(meshes in binary or ASCII STL, boxes, cylinders, spheres, each at its ``<origin>`` and
``scale``) as a bounding capsule: the axis is the geometry's principal direction, the
radius the farthest point from it, and the end caps as far in as they can be while
still covering every point.  Numpy and the standard library only; the pose of each
link in its joint's frame comes from the caller (:class:`arm_sim.spatial_arm.SpatialArm`).
"""

from __future__ import annotations

import math
import struct
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import NamedTuple

import numpy as np

from arm_sim.robot_files import resolve

__all__ = ["Capsule", "collision_points", "fit_capsule", "read_stl"]


class Capsule(NamedTuple):
    """A segment ``a -> b`` (3,) in the frame it is fixed in, with a ``radius`` [m]."""

    a: np.ndarray
    b: np.ndarray
    radius: float


def read_stl(path: str | Path) -> np.ndarray:
    """The vertices ``(3 k, 3)`` of an STL file's triangles (binary or ASCII)."""
    data = Path(path).read_bytes()
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if 84 + 50 * count == len(data):  # binary: 80-byte header, count, 50 bytes each
            rec = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            tri = np.frombuffer(data, dtype=rec, count=count, offset=84)
            return tri["v"].reshape(-1, 3).astype(float)
    text = data.decode("ascii", errors="replace")
    pts = [
        [float(x) for x in line.split()[1:4]]
        for line in text.splitlines()
        if line.strip().startswith("vertex")
    ]
    if not pts:
        raise ValueError(f"{path}: not an STL file (neither binary nor ASCII vertices)")
    return np.array(pts, dtype=float)


def _rpy(rpy) -> np.ndarray:
    """The rotation matrix of URDF roll, pitch, yaw (fixed axes x, y, z)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))  # fmt: skip
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _numbers(el, attr: str, default: str) -> np.ndarray:
    text = el.get(attr) if el is not None else None
    return np.array([float(x) for x in (text or default).split()])


def _circle(radius: float, z: float, k: int = 24) -> np.ndarray:
    ang = np.linspace(0.0, 2.0 * math.pi, k, endpoint=False)
    return np.stack([radius * np.cos(ang), radius * np.sin(ang), np.full(k, z)], axis=1)


def _sphere(radius: float) -> np.ndarray:
    """Points on a sphere (a geodesic sampling: the poles and 6 rings of 12)."""
    pts = [[0.0, 0.0, radius], [0.0, 0.0, -radius]]
    for lat in np.linspace(-75.0, 75.0, 6):
        c, z = radius * math.cos(math.radians(lat)), radius * math.sin(math.radians(lat))
        pts += _circle(c, z, 12).tolist()
    return np.array(pts)


def _geometry_points(geometry, base: Path) -> np.ndarray:
    """The points of one ``<geometry>`` in its own frame."""
    mesh, box = geometry.find("mesh"), geometry.find("box")
    cylinder, sphere = geometry.find("cylinder"), geometry.find("sphere")
    capsule = geometry.find("capsule")
    if mesh is not None:
        name = mesh.get("filename", "")
        path = resolve(name) if "://" in name else (base / name)
        scale = _numbers(mesh, "scale", "1 1 1")
        return read_stl(path) * scale if str(path).lower().endswith(".stl") else _mesh_error(path)
    if box is not None:
        half = 0.5 * _numbers(box, "size", "0 0 0")
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return corners * half
    if cylinder is not None or capsule is not None:
        el = cylinder if cylinder is not None else capsule
        r, length = float(el.get("radius")), float(el.get("length"))
        rings = np.vstack([_circle(r, -0.5 * length), _circle(r, 0.5 * length)])
        if capsule is None:
            return rings
        caps = _sphere(r)
        return np.vstack([rings, caps + [0, 0, 0.5 * length], caps - [0, 0, 0.5 * length]])
    if sphere is not None:
        return _sphere(float(sphere.get("radius")))
    raise ValueError("a <collision> without mesh, box, cylinder, capsule or sphere")


def _mesh_error(path: Path) -> np.ndarray:
    raise ValueError(f"{path}: only STL collision meshes are read (give arm capsules instead)")


def collision_points(urdf: str | Path) -> dict[str, np.ndarray]:
    """``{link: (k, 3)}`` the points of each link's collision geometry in the link's frame
    (links without ``<collision>`` are left out)."""
    path = resolve(urdf)
    root = ET.fromstring(path.read_text())
    out = {}
    for link in root.findall("link"):
        pts = []
        for col in link.findall("collision"):
            geometry = col.find("geometry")
            if geometry is None:
                continue
            origin = col.find("origin")
            R = _rpy(_numbers(origin, "rpy", "0 0 0"))
            p = _numbers(origin, "xyz", "0 0 0")
            pts.append(_geometry_points(geometry, path.parent) @ R.T + p)
        if pts:
            out[link.get("name")] = np.vstack(pts)
    return out


def fit_capsule(points: np.ndarray) -> Capsule:
    """A capsule that holds every point (module doc): the principal axis of the points,
    the radius of the farthest from it, the caps pulled in as far as they still cover."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    c = P.mean(axis=0)
    X = P - c
    _, vecs = np.linalg.eigh(X.T @ X)
    u = vecs[:, -1]
    t = X @ u
    rho = np.linalg.norm(X - np.outer(t, u), axis=1)
    r = float(rho.max())
    reach = np.sqrt(np.maximum(r * r - rho * rho, 0.0))
    t1, t0 = float(np.max(t - reach)), float(np.min(t + reach))
    if t0 > t1:  # short: a sphere about the middle holds them
        mid = c + 0.5 * (t0 + t1) * u
        return Capsule(mid, mid.copy(), float(np.linalg.norm(P - mid, axis=1).max()))
    return Capsule(c + t0 * u, c + t1 * u, r)
