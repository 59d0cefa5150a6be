"""Setpoints from a trajectory, started from the measured state when asked."""

from __future__ import annotations

import numpy as np

from arm_control.trajectories import Trajectory
from arm_msgs_py.reference import Reference
from arm_sim.robot_model import RobotModel

__all__ = ["SetpointGenerator", "measured_start"]


class SetpointGenerator:
    """Samples a :class:`Trajectory` as :class:`Reference` objects.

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

    def start(self, measured: Reference) -> None:
        """Begin from the measured values and rates of the coordinates (all needed)."""
        if not self.start_from_measured:
            self.trajectory = self.planned
            return
        coords = self.planned.coordinates
        mine = measured.select(coords)
        if mine is None:
            missing = [c for c in coords if c not in measured.coordinates]
            raise ValueError(f"measured state lacks coordinates {missing}")
        self.trajectory = self.planned.with_start(mine.position, mine.velocity)

    def sample(self, t: float) -> Reference | None:
        return None if self.trajectory is None else self.trajectory.sample(t)


def measured_start(arm: RobotModel, q) -> Reference:
    """The measured start of every coordinate, from one state's joint angles: the
    angles themselves and the arm's forward kinematics of them (a planar arm's
    ``theta, x, y``); at rest (the trajectory starts at rest, as every scenario does).

    Measured from the joint angles alone, as a real arm's trajectory generator does
    (it has encoders, not a pose sensor): the start depends on one message, the
    first state, and never on whether another topic's first message has arrived."""
    q = np.asarray(q, dtype=float)
    if q.shape != (arm.n,):
        raise ValueError(f"the start: expected {arm.n} joint angles, got {q.size}")
    coords = arm.setpoint_coordinates
    values = [*q.tolist(), *np.asarray(arm.forward_kinematics(q), dtype=float).tolist()]
    return Reference.at_rest(coords, values)
