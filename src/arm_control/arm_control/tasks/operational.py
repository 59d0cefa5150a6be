"""Operational-space tasks on any subset of the end-effector coordinates [theta, x, y]."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from arm_control.state import ControlState
from arm_control.tasks.base import Reference, Task
from arm_control.tasks.operational_rows import operational_rows
from arm_msgs_py.names import OPERATIONAL as OPERATIONAL_COORDINATES
from arm_msgs_py.paramspec import ParamError, ParamSpec
from arm_sim.world import Obstacles

__all__ = ["OPERATIONAL_COORDINATES", "OperationalTask", "OrientationTask"]


class OperationalTask(Task):
    """``X`` = the chosen rows of ``[theta, x, y]`` of the end effector (the seed's Q3
    uses all three, Q5 uses x, y): ``J`` and ``J-dot qd`` are the same rows of the
    model's.  As the only level with all three rows on a three-link arm it gives the
    seed's ``tau = A J^+ (Xdd_ref - J-dot qd) + b``."""

    name = "operational"
    summary = "end-effector tracking"
    default_kp, default_kd = 100.0, 20.0

    @classmethod
    def extra_parameters(cls) -> tuple[ParamSpec, ...]:
        return (
            ParamSpec(
                f"tasks.{cls.name}.coordinates",
                "string_array",
                list(OPERATIONAL_COORDINATES),
                "which end-effector coordinates the operational task controls (theta, x, y)",
            ),
        )

    @classmethod
    def from_params(cls, p: Mapping[str, Any], n: int, world: Obstacles) -> OperationalTask:
        return cls(cls.param(p, "kp"), cls.param(p, "kd"), cls.param(p, "coordinates"))

    def __init__(
        self, kp: float, kd: float, coordinates: Sequence[str] = OPERATIONAL_COORDINATES
    ) -> None:
        super().__init__(kp, kd)
        coords = tuple(coordinates)
        bad = [c for c in coords if c not in OPERATIONAL_COORDINATES]
        if bad or not coords or len(set(coords)) != len(coords):
            raise ParamError(
                f"tasks.{self.name}.coordinates: expected distinct names from "
                f"{list(OPERATIONAL_COORDINATES)}, got {list(coords)}"
            )
        self.coordinates = coords
        self._rows = np.array([OPERATIONAL_COORDINATES.index(c) for c in coords], dtype=np.int64)

    def value(self, state: ControlState) -> np.ndarray:
        return state.terms.X[self._rows]

    def jacobian(self, state: ControlState) -> np.ndarray:
        return state.terms.J[self._rows]

    def jacobian_dot_qdot(self, state: ControlState) -> np.ndarray:
        return state.terms.Jdot_qd[self._rows]

    def fill(self, state: ControlState, ref: Reference, out: np.ndarray) -> None:
        t = state.terms
        operational_rows(
            self._rows, t.X, t.Xd, t.J, t.Jdot_qd,
            ref.position, ref.velocity, ref.acceleration, self.kp, self.kd, out,
        )  # fmt: skip


class OrientationTask(OperationalTask):
    """The end-effector angle ``theta = sum(q)`` alone (the seed's Q4 main task,
    ``J_1 = [1 1 1]``)."""

    name = "orientation"
    summary = "end-effector angle"
    default_kp, default_kd = 100.0, 20.0

    @classmethod
    def extra_parameters(cls) -> tuple[ParamSpec, ...]:
        return ()

    @classmethod
    def from_params(cls, p: Mapping[str, Any], n: int, world: Obstacles) -> OrientationTask:
        return cls(cls.param(p, "kp"), cls.param(p, "kd"))

    def __init__(self, kp: float, kd: float) -> None:
        super().__init__(kp, kd, ("theta",))
