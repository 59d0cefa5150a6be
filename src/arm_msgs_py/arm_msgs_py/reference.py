"""The one reference type, from the trajectory planner to the tasks (pure, numpy).

A :class:`Reference` is what a setpoint message carries: named coordinates
(``joint1..N``, ``theta``, ``x``, ``y``, or a task's own) with the desired
position, velocity and acceleration of each.  The trajectory samples one, the
setpoint message carries it, and each task selects the rows of its coordinates.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["Reference"]


class Reference(NamedTuple):
    """Desired position, velocity and acceleration of ``coordinates``, each (m,)."""

    coordinates: tuple[str, ...]
    position: np.ndarray  # (m,) [rad or m]
    velocity: np.ndarray  # (m,) [rad/s or m/s]
    acceleration: np.ndarray  # (m,) [rad/s^2 or m/s^2]

    @classmethod
    def at_rest(cls, coordinates: Sequence[str], position) -> Reference:
        """Hold ``position`` with zero velocity and acceleration."""
        p = np.array(position, dtype=float)
        return cls(tuple(coordinates), p, np.zeros_like(p), np.zeros_like(p))

    def select(self, coordinates: Sequence[str]) -> Reference | None:
        """The rows of ``coordinates`` in their order; None if one is missing."""
        if tuple(coordinates) == self.coordinates:
            return self
        try:
            idx = [self.coordinates.index(c) for c in coordinates]
        except ValueError:
            return None
        return Reference(
            tuple(coordinates), self.position[idx], self.velocity[idx], self.acceleration[idx]
        )

    def stopped(self) -> Reference:
        """The same positions, at rest (a stale setpoint is held this way)."""
        return Reference.at_rest(self.coordinates, self.position)
