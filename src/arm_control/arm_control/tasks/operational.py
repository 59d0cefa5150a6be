"""Operational-space tasks on any subset of the controlled frame's coordinates: a planar
arm's ``theta, x, y`` (the compiled rows), or a spatial arm's ``x, y, z, rx, ry, rz``
(:class:`FrameTask`: the orientation error taken on SO(3), :mod:`arm_control.so3`).  Which
one a stack gets follows the robot model's coordinates."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from arm_control.rotation_path import ROTATION
from arm_control.so3 import orientation_error
from arm_control.state import ControlState
from arm_control.tasks.base import Reference, Task
from arm_control.tasks.operational_rows import frame_rows, operational_rows
from arm_msgs_py.names import OPERATIONAL as OPERATIONAL_COORDINATES
from arm_msgs_py.paramspec import ParamError, ParamSpec
from arm_sim.robot_model import RobotModel
from arm_sim.world import Obstacles

__all__ = ["OPERATIONAL_COORDINATES", "ROTATION", "FrameTask", "OperationalTask", "OrientationTask"]


class OperationalTask(Task):
    """``X`` = the chosen rows of ``[theta, x, y]`` of the end effector (the assignment's Q3
    uses all three, Q5 uses x, y): ``J`` and ``J-dot qd`` are the same rows of the
    model's.  As the only level with all three rows on a three-link arm it gives the
    assignment's ``tau = A J^+ (Xdd_ref - J-dot qd) + b``."""

    name = "operational"
    summary = "end-effector tracking"
    default_kp, default_kd = 100.0, 20.0

    @classmethod
    def extra_parameters(cls) -> tuple[ParamSpec, ...]:
        return (
            ParamSpec(
                f"tasks.{cls.name}.coordinates",
                "string_array",
                [],
                "which coordinates of the controlled frame the operational task controls: of a "
                "planar arm theta, x, y; of a spatial arm x, y, z and rx, ry, rz (its orientation, "
                "all three or none); [] = all of them",
            ),
        )

    @classmethod
    def from_params(cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> Task:
        coords = cls.param(p, "coordinates") or arm.coordinates
        if tuple(arm.coordinates) != OPERATIONAL_COORDINATES:  # a spatial frame
            return FrameTask(cls.param(p, "kp"), cls.param(p, "kd"), coords, arm.coordinates)
        return cls(cls.param(p, "kp"), cls.param(p, "kd"), coords)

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
    """The end-effector angle ``theta = sum(q)`` alone (the assignment's Q4 main task,
    ``J_1 = [1 1 1]``)."""

    name = "orientation"
    summary = "end-effector angle"
    default_kp, default_kd = 100.0, 20.0

    @classmethod
    def extra_parameters(cls) -> tuple[ParamSpec, ...]:
        return ()

    @classmethod
    def from_params(cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> Task:
        if tuple(arm.coordinates) != OPERATIONAL_COORDINATES:  # a spatial frame's orientation
            kp, kd = cls.param(p, "kp"), cls.param(p, "kd")
            return FrameTask(kp, kd, ROTATION, arm.coordinates, name=cls.name)
        return cls(cls.param(p, "kp"), cls.param(p, "kd"))

    def __init__(self, kp: float, kd: float) -> None:
        super().__init__(kp, kd, ("theta",))


class FrameTask(OperationalTask):
    """The chosen coordinates of a spatial arm's controlled frame: its origin ``x, y, z``
    [m] and its orientation ``rx, ry, rz`` (all three or none).  The Jacobian's rotation
    rows are the frame's angular velocity in world axes, so the orientation error is
    ``log(R_des R^T)`` (:func:`arm_control.so3.orientation_error`) and the rate error
    ``omega_des - omega``: a reference's rotation rows are a rotation vector, and its
    velocity and acceleration rows the angular velocity and acceleration."""

    def __init__(
        self,
        kp: float,
        kd: float,
        coordinates: Sequence[str],
        frame_coordinates: Sequence[str],
        name: str = "operational",
    ) -> None:
        self.name = name  # the registered task it stands for (operational, orientation)
        Task.__init__(self, kp, kd)
        coords, known = tuple(coordinates), tuple(frame_coordinates)
        bad = [c for c in coords if c not in known]
        if bad or not coords or len(set(coords)) != len(coords):
            raise ParamError(
                f"tasks.{self.name}.coordinates: expected distinct names from {list(known)}, "
                f"got {list(coords)}"
            )
        rot = [c for c in coords if c in ROTATION]
        if rot and len(rot) != 3:
            raise ParamError(
                f"tasks.{self.name}.coordinates: an orientation is rx, ry and rz together "
                f"(a rotation vector), got {rot}"
            )
        self.coordinates = coords
        self._rows = np.array([known.index(c) for c in coords], dtype=np.int64)
        self._rot = [coords.index(c) for c in ROTATION] if rot else None
        self._frame_rot = [known.index(c) for c in ROTATION] if rot else None
        none = np.full(3, -1, dtype=np.int64)
        self._rot_rows = np.array(self._rot, dtype=np.int64) if rot else none
        self._frame_rot_rows = np.array(self._frame_rot, dtype=np.int64) if rot else none

    def error(self, state: ControlState, ref: Reference) -> np.ndarray:
        X = state.terms.X
        e = ref.position - X[self._rows]
        if self._rot is not None:
            e[self._rot] = orientation_error(ref.position[self._rot], X[self._frame_rot])
        return e

    def fill(self, state: ControlState, ref: Reference, out: np.ndarray) -> None:
        """The rows of :meth:`Task.fill` with :meth:`error`, compiled
        (:func:`arm_control.tasks.operational_rows.frame_rows`)."""
        t = state.terms
        frame_rows(
            self._rows, self._rot_rows, self._frame_rot_rows, t.X, t.Xd, t.J, t.Jdot_qd,
            ref.position, ref.velocity, ref.acceleration, self.kp, self.kd, out,
        )  # fmt: skip
