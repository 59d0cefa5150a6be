"""Obstacle avoidance for the end effector (the seed's Q5, with its math corrected).

Obstacles are line segments ``p1 -> p2`` in the plane (``infinite_lines`` gives
the seed's unclamped line through p1, p2).  For the end effector ``p`` the
closest obstacle point is ``p_proj = p1 + clamp(a.b / a.a, 0, 1) a`` with
``a = p2 - p1``, ``b = p - p1`` (the seed's ``p1 + a a^T b / a^T a``, clamped).
The task coordinate of each obstacle is the distance ``d = ||p - p_proj||``
along the unit normal ``n = (p - p_proj) / d``.

Corrections to the seed (see DESIGN.md):

* ``J_obs = R^-1 S R J_p`` has rank one, so ``(J_obs A^-1 J_obs^T)^-1`` does
  not exist.  This task uses the one-row normal-direction Jacobian
  ``J_d = n^T J_p`` (1, N) per obstacle, which spans the same row space.
* ``J-dot qd`` of ``d``: ``n^T (J_p-dot qd)`` plus, where the closest point is
  a segment end (so ``n`` turns), ``|pd_perp|^2 / d`` with ``pd_perp`` the
  velocity across the normal.
* With ``V = (d - d*)^2`` the gradient along the normal is ``2 (d - d*)`` (the
  seed writes ``|| d_obs - beta ||``), and the damping opposes velocity:
  ``dd_ref = -kp dV/dd - kd d-dot = 2 kp (d* - d) - kd d-dot``.

Safety: the end effector must stay outside ``beta`` (the safety distance).  The
task is active inside the activation distance ``d* = beta + margin`` and
pushes back towards ``d*``; its activation rises smoothly (C1 smoothstep) from
0 at ``d*`` to 1 at ``beta + margin / 2``, so switching it on and off never
makes the torque jump, and it holds strict priority well before ``beta``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from arm_control.errors import ConfigError
from arm_control.state import ControlState
from arm_control.tasks.base import Reference, Task, TaskTerms

__all__ = ["ObstacleAvoidanceTask", "closest_point", "parse_segments"]


def parse_segments(flat: Sequence[float]) -> np.ndarray:
    """``(k, 4)`` segments from the flat parameter ``obstacles.segments`` (x1 y1 x2 y2 ...)."""
    arr = np.asarray(list(flat), dtype=float)
    if arr.ndim != 1 or arr.size % 4 != 0:
        raise ConfigError(
            f"obstacles.segments: expected a flat list of 4 numbers per segment (x1 y1 x2 y2), got {arr.size} numbers"
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError("obstacles.segments: values must be finite")
    segs = arr.reshape(-1, 4)
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    if np.any(lengths <= 1e-9):
        raise ConfigError(
            f"obstacles.segments: segment(s) {np.flatnonzero(lengths <= 1e-9).tolist()} have equal end points"
        )
    return segs


def closest_point(
    p: np.ndarray, seg: np.ndarray, infinite: bool = False
) -> tuple[np.ndarray, bool]:
    """Closest point of the segment (or its line) to ``p``, and whether it is an end point."""
    p1 = seg[:2]
    a = seg[2:] - p1
    s = float(a @ (p - p1)) / float(a @ a)
    if infinite or 0.0 < s < 1.0:
        return p1 + s * a, False
    return (p1 if s <= 0.0 else seg[2:]).copy(), True


def smoothstep(x: float) -> float:
    """C1 ramp from 0 (x <= 0) to 1 (x >= 1)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


class ObstacleAvoidanceTask(Task):
    """One row per obstacle segment: the end effector's distance to it (see module doc)."""

    name = "obstacle"

    def __init__(
        self,
        kp: float,
        kd: float,
        segments,
        safety_distance: float,
        activation_margin: float,
        infinite_lines: bool = False,
    ) -> None:
        super().__init__(kp, kd)
        segs = parse_segments(np.asarray(segments, dtype=float).ravel())
        if len(segs) == 0:
            raise ConfigError("obstacles.segments: the obstacle task needs at least one segment")
        beta = float(safety_distance)
        if not (math.isfinite(beta) and beta > 0.0):
            raise ConfigError(
                f"obstacles.safety_distance: must be finite and > 0 [m], got {safety_distance!r}"
            )
        margin = float(activation_margin)
        if not (math.isfinite(margin) and margin > 0.0):
            raise ConfigError(
                f"tasks.obstacle.activation_margin: must be finite and > 0 [m], got {activation_margin!r}"
            )
        self.segments = segs
        self.safety_distance = beta
        self.activation_margin = margin
        self.activation_distance = beta + margin  # d*
        self.infinite_lines = bool(infinite_lines)
        self.coordinates = tuple(f"obstacle{i + 1}" for i in range(len(segs)))
        self.fixed_reference = Reference(
            np.full(len(segs), self.activation_distance), np.zeros(len(segs)), np.zeros(len(segs))
        )

    def geometry(self, p: np.ndarray) -> list[tuple[float, np.ndarray, bool]]:
        """Per obstacle: distance d [m], unit normal n (away from the obstacle), end-point flag."""
        out = []
        for seg in self.segments:
            c, at_end = closest_point(p, seg, self.infinite_lines)
            v = p - c
            d = math.hypot(v[0], v[1])
            if d > 1e-12:
                n = v / d
            else:  # on the obstacle: push to the left of p1 -> p2
                a = seg[2:] - seg[:2]
                n = np.array([-a[1], a[0]]) / math.hypot(a[0], a[1])
            out.append((d, n, at_end))
        return out

    def evaluate(self, state: ControlState, ref: Reference) -> TaskTerms:
        """Distances, normal Jacobians, drifts, activations and ``dd_ref`` from one
        geometry pass (see the module docstring for the formulas)."""
        t = state.terms
        p, pd = t.X[1:], t.Xd[1:]
        Jp, drift = t.J[1:], t.Jdot_qd[1:]
        full = self.safety_distance + 0.5 * self.activation_margin
        span = self.activation_distance - full
        geo = self.geometry(p)
        d = np.array([g[0] for g in geo])
        J = np.array([n @ Jp for _, n, _ in geo])
        jdot = np.empty(len(geo))
        for i, (di, n, at_end) in enumerate(geo):
            v = float(n @ drift)
            if at_end and di > 1e-12:
                across = pd - (n @ pd) * n
                v += float(across @ across) / di
            jdot[i] = v
        h = np.array([smoothstep((self.activation_distance - di) / span) for di in d])
        acc = 2.0 * self.kp * (ref.position - d) - self.kd * (J @ state.qd)
        return TaskTerms(J, jdot, acc, ref.position - d, h)

    def value(self, state: ControlState) -> np.ndarray:
        return np.array([g[0] for g in self.geometry(state.terms.X[1:])])

    def jacobian(self, state: ControlState) -> np.ndarray:
        return self.evaluate(state, self.fixed_reference).J

    def jacobian_dot_qdot(self, state: ControlState) -> np.ndarray:
        return self.evaluate(state, self.fixed_reference).Jdot_qd

    def activation(self, state: ControlState) -> np.ndarray:
        return self.evaluate(state, self.fixed_reference).activation

    def acceleration_reference(
        self, state: ControlState, ref: Reference, J: np.ndarray
    ) -> np.ndarray:
        """``dd_ref = 2 kp (d* - d) - kd d-dot`` (the corrected seed law, see module doc)."""
        return self.evaluate(state, ref).acceleration
