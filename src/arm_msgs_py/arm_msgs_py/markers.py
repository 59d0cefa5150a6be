"""Markers of the world frame: one marker of a kind (:func:`marker`), and a spatial arm's
obstacles drawn as spheres, cylinders and cubes (:func:`solid_markers`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from arm_msgs_py.names import WORLD_FRAME

__all__ = ["color", "marker", "solid_markers"]


def color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


def marker(ns: str, mid: int, kind: int, scale: float, rgba: ColorRGBA) -> Marker:
    """One marker in the world frame, unstamped (its filler stamps it when it sends it)."""
    m = Marker()
    m.header.frame_id = WORLD_FRAME
    m.ns = ns
    m.id = mid
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    m.color = rgba
    return m


def _axis_quaternion(d: np.ndarray) -> tuple[float, float, float, float]:
    """The rotation ``(x, y, z, w)`` taking the z axis onto the unit vector ``d``."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c < -1.0 + 1e-12:
        return 1.0, 0.0, 0.0, 0.0
    axis = np.cross(z, d)
    w = 1.0 + c
    norm = math.sqrt(w * w + float(axis @ axis))
    return axis[0] / norm, axis[1] / norm, axis[2] / norm, w / norm


def solid_markers(solids: Sequence[tuple]) -> list[Marker]:
    """3D obstacles as markers (namespace ``obstacles``, and ``safety_band`` for the same
    shapes grown by the safety distance, translucent): ``("sphere", centre, radius)``,
    ``("capsule", p1, p2, radius)`` (a cylinder and two spheres), ``("box", centre, sizes)``,
    each with a last element ``band`` (True: the band's)."""
    out = []
    for k, (kind, *geo, band) in enumerate(solids):
        ns, rgba = (
            ("safety_band", color(0.8, 0.1, 0.1, 0.15))
            if band
            else ("obstacles", color(0.8, 0.1, 0.1, 0.8))
        )
        base = 100 + 4 * k
        if kind == "sphere":
            m = marker(ns, base, Marker.SPHERE, 2.0 * geo[1], rgba)
            m.pose.position = Point(x=geo[0][0], y=geo[0][1], z=geo[0][2])
            out.append(m)
        elif kind == "capsule":
            p1, p2, r = np.asarray(geo[0], float), np.asarray(geo[1], float), float(geo[2])
            axis = p2 - p1
            length = float(np.linalg.norm(axis))
            m = marker(ns, base, Marker.CYLINDER, 2.0 * r, rgba)
            m.scale.z = length
            mid = 0.5 * (p1 + p2)
            m.pose.position = Point(x=mid[0], y=mid[1], z=mid[2])
            qx, qy, qz, qw = _axis_quaternion(axis / length)
            m.pose.orientation.x, m.pose.orientation.y = qx, qy
            m.pose.orientation.z, m.pose.orientation.w = qz, qw
            out.append(m)
            for e, p in enumerate((p1, p2)):
                cap = marker(ns, base + 1 + e, Marker.SPHERE, 2.0 * r, rgba)
                cap.pose.position = Point(x=p[0], y=p[1], z=p[2])
                out.append(cap)
        elif kind == "box":
            m = marker(ns, base, Marker.CUBE, 1.0, rgba)
            m.pose.position = Point(x=geo[0][0], y=geo[0][1], z=geo[0][2])
            m.scale.x, m.scale.y, m.scale.z = (float(v) for v in geo[1])
            out.append(m)
        else:
            raise ValueError(f"solid_markers: unknown shape {kind!r}")
    return out
