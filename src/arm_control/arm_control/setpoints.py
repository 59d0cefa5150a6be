"""Setpoints from a trajectory, started from the measured state when asked."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from arm_control.trajectories import Trajectory

__all__ = ["SetpointGenerator", "start_values"]


class SetpointGenerator:
    """Samples a :class:`Trajectory` as ``{coordinate: (position, velocity, acceleration)}``.

    With ``start_from_measured`` the first waypoint (and its velocity) is
    replaced by the measured value of each coordinate when :meth:`start` is
    called with the first state, so the trajectory begins where the arm is.
    Until then :meth:`sample` returns None (nothing to publish yet).
    """

    def __init__(self, trajectory: Trajectory, start_from_measured: bool = True) -> None:
        self.planned = trajectory
        self.trajectory: Trajectory | None = None if start_from_measured else trajectory
        self.start_from_measured = start_from_measured

    @property
    def started(self) -> bool:
        return self.trajectory is not None

    def start(self, measured: Mapping[str, tuple[float, float]]) -> None:
        """Begin from the measured ``{coordinate: (value, rate)}`` (all coordinates needed)."""
        if not self.start_from_measured:
            self.trajectory = self.planned
            return
        coords = self.planned.coordinates
        missing = [c for c in coords if c not in measured]
        if missing:
            raise ValueError(f"measured state lacks coordinates {missing}")
        self.trajectory = self.planned.with_start(
            [measured[c][0] for c in coords], [measured[c][1] for c in coords]
        )

    def sample(self, t: float) -> dict[str, tuple[float, float, float]] | None:
        if self.trajectory is None:
            return None
        s = self.trajectory.sample(t)
        return {
            c: (float(s.position[i]), float(s.velocity[i]), float(s.acceleration[i]))
            for i, c in enumerate(self.trajectory.coordinates)
        }


def start_values(q, ee_xy) -> dict[str, tuple[float, float]]:
    """The measured start of every coordinate as the trajectory node sees it: joint
    angles from /joint_states, theta = sum(q), x and y from /arm/ee_pose; rates zero
    (the trajectory starts at rest, as every scenario does)."""
    q = [float(v) for v in q]
    values = {f"joint{i + 1}": (v, 0.0) for i, v in enumerate(q)}
    values["theta"] = (float(np.sum(q)), 0.0)
    values["x"] = (float(ee_xy[0]), 0.0)
    values["y"] = (float(ee_xy[1]), 0.0)
    return values
