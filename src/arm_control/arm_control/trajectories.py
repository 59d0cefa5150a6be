r"""Polynomial trajectories for any named coordinate (joints, theta, x, y, z; and an
orientation rx, ry, rz on SO(3), :mod:`arm_control.rotation_path`).

The assignment's Q2 cubic: given ``q0, qd0`` at ``t0`` and ``qf, qdf`` at ``tf``,

    [ t0^3    t0^2  t0  1 ] [a]   [q0 ]
    [ 3 t0^2  2 t0  1   0 ] [b] = [qd0]
    [ tf^3    tf^2  tf  1 ] [c]   [qf ]
    [ 3 tf^2  2 tf  1   0 ] [d]   [qdf]

(the assignment's right-hand side reads ``[q0, q0, qf, qf]``: a typo, corrected here),
``q(t) = a t^3 + b t^2 + c t + d``, ``qd = 3a t^2 + 2b t + c``, ``qdd = 6a t + 2b``.
The quintic adds zero boundary accelerations (continuous acceleration, no jump
in the feed-forward torque).  Internally each segment is written in the local
time ``s = t - t0``, which solves the same system better conditioned.

A :class:`Trajectory` strings segments through waypoints at given times for
several coordinates at once and holds the end values before the first and
after the last time.  The generator is agnostic to what a coordinate means,
as the assignment notes.  Samples are :class:`~arm_msgs_py.reference.Reference`\ s, the
type the tasks read.  Sampling is the compiled
:func:`arm_control.kernels.sample_piecewise`; only numpy and numba are imported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from arm_control import kernels
from arm_control.rotation_path import ROTATION, RotationPath
from arm_msgs_py.reference import Reference

__all__ = ["KINDS", "Trajectory", "cubic_coefficients", "quintic_coefficients"]

KINDS = ("cubic", "quintic")


def _finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return v


def cubic_coefficients(t0, tf, q0, qd0, qf, qdf) -> np.ndarray:
    """``[a, b, c, d]`` of the assignment's cubic in absolute time ``t`` (the 4x4 system above)."""
    t0, tf = _finite("t0", t0), _finite("tf", tf)
    if not tf > t0:
        raise ValueError(f"tf must be > t0, got t0={t0}, tf={tf}")
    M = np.array(
        [
            [t0**3, t0**2, t0, 1.0],
            [3 * t0**2, 2 * t0, 1.0, 0.0],
            [tf**3, tf**2, tf, 1.0],
            [3 * tf**2, 2 * tf, 1.0, 0.0],
        ]
    )
    rhs = np.array([_finite(n, v) for n, v in (("q0", q0), ("qd0", qd0), ("qf", qf), ("qdf", qdf))])
    return np.linalg.solve(M, rhs)


def quintic_coefficients(t0, tf, q0, qd0, qf, qdf, qdd0=0.0, qddf=0.0) -> np.ndarray:
    """``[a5 .. a0]`` of the quintic through position, velocity and acceleration at both ends."""
    t0, tf = _finite("t0", t0), _finite("tf", tf)
    if not tf > t0:
        raise ValueError(f"tf must be > t0, got t0={t0}, tf={tf}")

    def rows(t):
        return [
            [t**5, t**4, t**3, t**2, t, 1.0],
            [5 * t**4, 4 * t**3, 3 * t**2, 2 * t, 1.0, 0.0],
            [20 * t**3, 12 * t**2, 6 * t, 2.0, 0.0, 0.0],
        ]

    M = np.array(rows(t0) + rows(tf))
    values = (("q0", q0), ("qd0", qd0), ("qdd0", qdd0), ("qf", qf), ("qdf", qdf), ("qddf", qddf))
    return np.linalg.solve(M, np.array([_finite(n, v) for n, v in values]))


def _local_coefficients(kind: str, T: float, p0, v0, p1, v1) -> np.ndarray:
    """(degree+1, m) coefficients in local time s in [0, T], highest power first."""
    if kind == "cubic":
        return np.stack([cubic_coefficients(0.0, T, *args) for args in zip(p0, v0, p1, v1)], axis=1)
    return np.stack([quintic_coefficients(0.0, T, *args) for args in zip(p0, v0, p1, v1)], axis=1)


class Trajectory:
    """A piecewise-polynomial trajectory of named coordinates through waypoints.

    ``times`` (k+1,) strictly increasing [s]; ``waypoints`` (k+1, m) positions
    of the ``coordinates`` (m names); ``velocities`` (k+1, m) at the waypoints,
    or None: zero at both ends and, inside, the mean of the neighbouring
    segment slopes where they agree in sign, else zero (Craig's heuristic).
    ``kind`` is "cubic" (the assignment's) or "quintic" (zero boundary accelerations).
    Before ``times[0]`` and after ``times[-1]`` the end position is held with
    zero velocity and acceleration.
    """

    def __init__(
        self,
        coordinates: Sequence[str],
        times: Sequence[float],
        waypoints,
        velocities=None,
        kind: str = "cubic",
    ) -> None:
        coords = tuple(str(c) for c in coordinates)
        if not coords:
            raise ValueError("coordinates: at least one coordinate is needed")
        if len(set(coords)) != len(coords):
            raise ValueError(f"coordinates: names must be unique, got {list(coords)}")
        if kind not in KINDS:
            raise ValueError(f"kind: must be one of {list(KINDS)}, got {kind!r}")
        t = np.asarray(times, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ValueError(f"times: need at least two times, got {np.asarray(times).tolist()}")
        if not np.all(np.isfinite(t)):
            raise ValueError(f"times: must be finite, got {t.tolist()}")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError(f"times: must be strictly increasing (tf > t0), got {t.tolist()}")
        m = len(coords)
        W = np.asarray(waypoints, dtype=float)
        if W.shape != (t.size, m):
            raise ValueError(
                f"waypoints: expected shape ({t.size}, {m}) for {t.size} times and "
                f"coordinates {list(coords)}, got {W.shape}"
            )
        if not np.all(np.isfinite(W)):
            raise ValueError("waypoints: must be finite")
        if velocities is None:
            V = self._heuristic_velocities(t, W)
        else:
            V = np.asarray(velocities, dtype=float)
            if V.shape != W.shape:
                raise ValueError(f"velocities: expected shape {W.shape}, got {V.shape}")
            if not np.all(np.isfinite(V)):
                raise ValueError("velocities: must be finite")
        rot = [coords.index(c) for c in ROTATION if c in coords]
        self._rot = np.array(rot, dtype=np.int64) if rot else None
        self._rotation: RotationPath | None = None
        if rot:
            # an orientation (rx, ry, rz: a rotation vector) turns on SO(3), segment by
            # segment about one axis, at rest at its waypoints (arm_control.rotation_path)
            if len(rot) != 3:
                raise ValueError(
                    f"coordinates: an orientation is rx, ry and rz together, got "
                    f"{[c for c in coords if c in ROTATION]}"
                )
            if velocities is not None and np.any(V[:, rot] != 0.0):
                raise ValueError(
                    "velocities: an orientation passes its waypoints at rest (0 for rx, ry, rz)"
                )
            V = V.copy()
            V[:, rot] = 0.0
            self._rotation = RotationPath(
                t,
                W[:, rot],
                lambda T: _local_coefficients(kind, T, [0.0], [0.0], [1.0], [0.0])[:, 0],
            )
        self.coordinates = coords
        self.kind = kind
        self.times = t
        self.waypoints = W
        self.velocities = V
        self._velocities_given = velocities is not None
        # (segments, degree+1, m), highest power first, in local time
        self._coeffs = np.stack(
            [
                _local_coefficients(kind, t[i + 1] - t[i], W[i], V[i], W[i + 1], V[i + 1])
                for i in range(t.size - 1)
            ]
        )

    @staticmethod
    def _heuristic_velocities(t: np.ndarray, W: np.ndarray) -> np.ndarray:
        V = np.zeros_like(W)
        if t.size > 2:
            slopes = np.diff(W, axis=0) / np.diff(t)[:, None]
            left, right = slopes[:-1], slopes[1:]
            V[1:-1] = np.where(np.sign(left) == np.sign(right), 0.5 * (left + right), 0.0)
        return V

    @property
    def t0(self) -> float:
        return float(self.times[0])

    @property
    def tf(self) -> float:
        return float(self.times[-1])

    def sample(self, t: float) -> Reference:
        """Position, velocity and acceleration (each (m,)) of the coordinates at time ``t`` [s]."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t: must be finite, got {t}")
        m = len(self.coordinates)
        pos, vel, acc = np.empty(m), np.empty(m), np.empty(m)
        kernels.sample_piecewise(
            self.times, self._coeffs, self.waypoints[0], self.waypoints[-1], t, pos, vel, acc
        )
        if self._rotation is not None:
            r, w, a = np.empty(3), np.empty(3), np.empty(3)
            self._rotation.sample(t, r, w, a)
            pos[self._rot], vel[self._rot], acc[self._rot] = r, w, a
        return Reference(self.coordinates, pos, vel, acc)

    def with_start(self, position, velocity=None) -> Trajectory:
        """The same trajectory with its first waypoint (and velocity) replaced, for
        starting from the measured state."""
        W = self.waypoints.copy()
        W[0] = np.asarray(position, dtype=float)
        if velocity is None and not self._velocities_given:
            return Trajectory(self.coordinates, self.times, W, None, self.kind)
        V = (
            self.velocities.copy()
            if self._velocities_given
            else self._heuristic_velocities(self.times, W)
        )
        if velocity is not None:
            V[0] = np.asarray(velocity, dtype=float)
        return Trajectory(self.coordinates, self.times, W, V, self.kind)
