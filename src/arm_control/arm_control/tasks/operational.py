"""Operational-space tasks on any subset of the end-effector coordinates [theta, x, y]."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from arm_control.errors import ConfigError
from arm_control.state import ControlState
from arm_control.tasks.base import Task

__all__ = ["OPERATIONAL_COORDINATES", "OperationalTask", "OrientationTask"]

OPERATIONAL_COORDINATES = ("theta", "x", "y")


class OperationalTask(Task):
    """``X`` = the chosen rows of ``[theta, x, y]`` of the end effector (the seed's Q3
    uses all three, Q5 uses x, y): ``J`` and ``J-dot qd`` are the same rows of the
    model's.  As the only level with all three rows on a three-link arm it gives the
    seed's ``tau = A J^+ (Xdd_ref - J-dot qd) + b``."""

    name = "operational"

    def __init__(
        self, kp: float, kd: float, coordinates: Sequence[str] = OPERATIONAL_COORDINATES
    ) -> None:
        super().__init__(kp, kd)
        coords = tuple(coordinates)
        bad = [c for c in coords if c not in OPERATIONAL_COORDINATES]
        if bad or not coords or len(set(coords)) != len(coords):
            raise ConfigError(
                f"tasks.{self.name}.coordinates: expected distinct names from "
                f"{list(OPERATIONAL_COORDINATES)}, got {list(coords)}"
            )
        self.coordinates = coords
        self._rows = np.array([OPERATIONAL_COORDINATES.index(c) for c in coords])

    def value(self, state: ControlState) -> np.ndarray:
        return state.terms.X[self._rows]

    def jacobian(self, state: ControlState) -> np.ndarray:
        return state.terms.J[self._rows]

    def jacobian_dot_qdot(self, state: ControlState) -> np.ndarray:
        return state.terms.Jdot_qd[self._rows]


class OrientationTask(OperationalTask):
    """The end-effector angle ``theta = sum(q)`` alone (the seed's Q4 main task,
    ``J_1 = [1 1 1]``)."""

    name = "orientation"

    def __init__(self, kp: float, kd: float) -> None:
        super().__init__(kp, kd, ("theta",))
