"""The task interface: what one level of the stack needs from a task.

A task is a small object with its coordinates ``X`` (m of them), their
Jacobian ``J = dX/dq`` (m, N), the drift ``J-dot qd`` (m,), PD gains and a
reference.  Its desired acceleration is the assignment's

    Xdd_ref = Xdd_des + kp (X_des - X) + kd (Xd_des - Xd)

and the stack turns it into torque.  Tasks read the shared
:class:`~arm_control.state.ControlState` and never keep per-tick state.
A task's rows are equalities (track ``Xdd_ref``) unless the task sets
``inequality``: then each row is a lower bound ``J qdd + J-dot qd >= Xdd_ref``
(a barrier), which the stack enforces only where the rest of it would break it.

A task class owns its configuration: :meth:`Task.parameters` declares its ROS
parameters (``tasks.<name>.*``) and :meth:`Task.from_params` builds it from
validated values.  The registry in :mod:`arm_control.tasks` is the only list
of tasks; the controller's parameter table is derived from it.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from arm_control.errors import InvalidGain
from arm_control.kernels.layout import ACC, ERR, JDQ, H
from arm_control.state import ControlState
from arm_msgs_py.names import is_angle
from arm_msgs_py.paramspec import ParamError, ParamSpec
from arm_msgs_py.reference import Reference
from arm_sim.robot_model import RobotModel
from arm_sim.world import Obstacles

__all__ = [
    "GAIN_MAX",
    "BarrierTask",
    "CompiledBarrierTask",
    "Reference",
    "Task",
    "TaskTerms",
    "barrier_rates",
    "check_gain",
]

GAIN_MAX = 1.0e6  # [1/s^2] for kp, [1/s] for kd: beyond this a 1 kHz loop cannot follow


def check_gain(name: str, value) -> float:
    """A finite gain in [0, GAIN_MAX], or InvalidGain naming it."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidGain(f"{name}: expected a number, got {value!r}") from exc
    if not math.isfinite(v) or v < 0.0 or v > GAIN_MAX:
        raise InvalidGain(f"{name}: must be finite and in [0, {GAIN_MAX:g}], got {value!r}")
    return v


class TaskTerms(NamedTuple):
    """What the stack needs of one task at one tick."""

    J: np.ndarray  # (m, N)
    Jdot_qd: np.ndarray  # (m,)
    acceleration: np.ndarray  # (m,) Xdd_ref
    error: np.ndarray  # (m,) X_des - X
    activation: np.ndarray  # (m,) 1 in the hierarchy, 0 a barrier row left out (set by the stack)


class Task(ABC):
    """One prioritised objective.  Subclasses set ``name``, ``summary``, default gains,
    and ``coordinates`` (per instance where they depend on the configuration)."""

    name: str = ""
    summary: str = ""  # what the task does, for the parameter descriptions
    default_kp: float = 100.0  # [1/s^2]
    default_kd: float = 20.0  # [1/s]
    coordinates: tuple[str, ...] = ()
    # a task with its own fixed reference (posture target, obstacle distance) ignores setpoints
    fixed_reference: Reference | None = None
    # its error X_des - X is a tracking error (reported in the metrics); False for a task
    # whose coordinate is only a means (the obstacle distance)
    tracking_error: bool = True
    # it needs obstacles in the world: without them it is not built (and cannot be stacked)
    needs_obstacles: bool = False
    # its rows are lower bounds J qdd + J-dot qd >= Xdd_ref (barriers), not equalities
    inequality: bool = False

    @classmethod
    def parameters(cls) -> tuple[ParamSpec, ...]:
        """The task's ROS parameters: its gains and :meth:`extra_parameters`."""
        return (
            ParamSpec(
                f"tasks.{cls.name}.kp",
                "double",
                cls.default_kp,
                f"{cls.summary}: stiffness kp [1/s^2]",
                low=0.0,
                high=GAIN_MAX,
            ),
            ParamSpec(
                f"tasks.{cls.name}.kd",
                "double",
                cls.default_kd,
                f"{cls.summary}: damping kd [1/s]",
                low=0.0,
                high=GAIN_MAX,
            ),
            *cls.extra_parameters(),
        )

    @classmethod
    def extra_parameters(cls) -> tuple[ParamSpec, ...]:
        """Parameters beyond the gains (``tasks.<name>.*``)."""
        return ()

    @classmethod
    def available(cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> bool:
        """Whether the task can be built for this arm and world (the obstacle task needs
        obstacles, the joint-limit task joint limits): one that cannot is not built
        unless it is stacked, where it is an error with the reason."""
        return True

    @classmethod
    def param(cls, p: Mapping[str, Any], key: str) -> Any:
        """The value of ``tasks.<name>.<key>``."""
        return p[f"tasks.{cls.name}.{key}"]

    @classmethod
    def from_params(cls, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> Task:
        """The task configured from validated controller parameters for the robot model
        ``arm`` in ``world`` (ParamError with the reason)."""
        return cls(cls.param(p, "kp"), cls.param(p, "kd"))

    def __init__(self, kp: float, kd: float) -> None:
        self.kp = check_gain(f"tasks.{self.name}.kp", kp)
        self.kd = check_gain(f"tasks.{self.name}.kd", kd)

    @property
    def dim(self) -> int:
        return len(self.coordinates)

    def angles(self) -> tuple[bool, ...]:
        """Whether each coordinate is an angle [rad] (the figures draw those in deg)."""
        return tuple(is_angle(c) for c in self.coordinates)

    @abstractmethod
    def value(self, state: ControlState) -> np.ndarray:
        """Current task coordinates ``X(q)``, (m,)."""

    @abstractmethod
    def jacobian(self, state: ControlState) -> np.ndarray:
        """``J = dX/dq``, (m, N)."""

    @abstractmethod
    def jacobian_dot_qdot(self, state: ControlState) -> np.ndarray:
        """``J-dot qd``, (m,)."""

    def hold_reference(self, state: ControlState) -> Reference:
        """The reference that holds the current value (used when none is given)."""
        if self.fixed_reference is not None:
            return self.fixed_reference
        return Reference.at_rest(self.coordinates, self.value(state))

    def reference(self, setpoint: Reference | None) -> Reference | None:
        """This task's reference: its fixed one, or the setpoint's rows of its
        coordinates; None if the setpoint does not name them all."""
        if self.fixed_reference is not None:
            return self.fixed_reference
        return None if setpoint is None else setpoint.select(self.coordinates)

    def error(self, state: ControlState, ref: Reference) -> np.ndarray:
        """``X_des - X``, (m,)."""
        return ref.position - self.value(state)

    def acceleration_reference(
        self, state: ControlState, ref: Reference, J: np.ndarray
    ) -> np.ndarray:
        """``Xdd_ref = Xdd_des + kp (X_des - X) + kd (Xd_des - J qd)``, (m,)."""
        return (
            ref.acceleration
            + self.kp * self.error(state, ref)
            + self.kd * (ref.velocity - J @ state.qd)
        )

    def fill(self, state: ControlState, ref: Reference, out: np.ndarray) -> None:
        """Write this task's rows into ``out`` (m, N + 4): ``[J | J-dot qd | Xdd_ref |
        X_des - X | activation]`` (the layout of :mod:`arm_control.kernels`; the stack
        writes the activation).

        This generic version calls :meth:`jacobian`, :meth:`jacobian_dot_qdot`,
        :meth:`acceleration_reference` and :meth:`error`; the built-in tasks override
        it with their compiled kernel.
        """
        n = state.n
        J = self.jacobian(state)
        out[:, :n] = J
        out[:, n + JDQ] = self.jacobian_dot_qdot(state)
        out[:, n + ACC] = self.acceleration_reference(state, ref, J)
        out[:, n + ERR] = self.error(state, ref)
        out[:, n + H] = 1.0

    def evaluate(self, state: ControlState, ref: Reference) -> TaskTerms:
        """All the stack needs, as :meth:`fill` computes it (new arrays)."""
        n = state.n
        out = np.empty((self.dim, n + 4))
        self.fill(state, ref, out)
        return TaskTerms(
            out[:, :n], out[:, n + JDQ], out[:, n + ACC], out[:, n + ERR], out[:, n + H]
        )


def barrier_rates(kp: float, kd: float, task: str = "obstacle") -> tuple[float, float]:
    """A barrier's two rates ``g1 >= g2 > 0`` [1/s], the roots of ``s^2 + kd s + kp``
    negated; ParamError unless they are real and positive (``kd^2 >= 4 kp > 0``)."""
    disc = kd * kd - 4.0 * kp
    if not (kp > 0.0 and disc >= 0.0):
        raise ParamError(
            f"tasks.{task}: the barrier needs kp > 0 and kd^2 >= 4 kp (an overdamped bound), "
            f"got kp={kp!r}, kd={kd!r}: kd^2 - 4 kp = {disc:g}"
        )
    root = math.sqrt(disc)
    return 0.5 * (kd + root), 0.5 * (kd - root)


class BarrierTask(Task):
    """A task of barrier rows (second-order control barrier functions): each row the
    inequality ``d-ddot >= -kd d-dot - kp (d - d_b)`` with ``kd^2 >= 4 kp``, a
    ``tasks.<name>.margin``, and no tracking error of its own."""

    tracking_error = False
    inequality = True
    default_margin = 0.0
    margin_help = ""
    margin_high = 10.0

    @classmethod
    def margin_parameter(cls) -> ParamSpec:
        return ParamSpec(
            f"tasks.{cls.name}.margin",
            "double",
            cls.default_margin,
            cls.margin_help,
            low=0.0,
            high=cls.margin_high,
        )

    def __init__(self, kp: float, kd: float) -> None:
        super().__init__(kp, kd)
        self.rates = barrier_rates(self.kp, self.kd, self.name)


class CompiledBarrierTask(BarrierTask):
    """A barrier task whose compiled :meth:`fill` is its one implementation: the value,
    Jacobian, drift and least acceleration are read from the rows it fills at its fixed
    reference (the barrier distance)."""

    def angles(self) -> tuple[bool, ...]:
        return (False,) * self.dim  # distances [m]

    def value(self, state: ControlState) -> np.ndarray:
        """The distance of each pair [m]."""
        ref = self.fixed_reference
        return ref.position - self.evaluate(state, ref).error

    def jacobian(self, state: ControlState) -> np.ndarray:
        return self.evaluate(state, self.fixed_reference).J

    def jacobian_dot_qdot(self, state: ControlState) -> np.ndarray:
        return self.evaluate(state, self.fixed_reference).Jdot_qd

    def acceleration_reference(
        self, state: ControlState, ref: Reference, J: np.ndarray
    ) -> np.ndarray:
        """The least ``d-ddot`` each row allows: ``-kd d-dot - kp (d - d_b)``."""
        return self.evaluate(state, ref).acceleration
