"""The task interface: what one level of the stack needs from a task.

A task is a small object with its coordinates ``X`` (m of them), their
Jacobian ``J = dX/dq`` (m, N), the drift ``J-dot qd`` (m,), PD gains and a
reference.  Its desired acceleration is the seed's

    Xdd_ref = Xdd_des + kp (X_des - X) + kd (Xd_des - Xd)

and the stack turns it into torque.  Tasks read the shared
:class:`~arm_control.state.ControlState` and never keep per-tick state.
A task may be partly active (``activation`` in [0, 1] per row), which the
stack blends in without torque jumps.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from arm_control.errors import InvalidGain
from arm_control.state import ControlState

__all__ = ["GAIN_MAX", "Reference", "Task", "TaskTerms", "check_gain"]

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


class Reference(NamedTuple):
    """Desired position, velocity and acceleration of a task's coordinates, each (m,)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class TaskTerms(NamedTuple):
    """What the stack needs of one task at one tick."""

    J: np.ndarray  # (m, N)
    Jdot_qd: np.ndarray  # (m,)
    acceleration: np.ndarray  # (m,) Xdd_ref
    error: np.ndarray  # (m,) X_des - X
    activation: np.ndarray | None  # (m,) in [0, 1], or None for fully active


class Task(ABC):
    """One prioritised objective.  Subclasses set ``name`` and ``coordinates``."""

    name: str = ""
    coordinates: tuple[str, ...] = ()
    # a task with its own fixed reference (posture target, obstacle distance) ignores setpoints
    fixed_reference: Reference | None = None

    def __init__(self, kp: float, kd: float) -> None:
        self.kp = check_gain(f"tasks.{self.name}.kp", kp)
        self.kd = check_gain(f"tasks.{self.name}.kd", kd)

    @property
    def dim(self) -> int:
        return len(self.coordinates)

    @abstractmethod
    def value(self, state: ControlState) -> np.ndarray:
        """Current task coordinates ``X(q)``, (m,)."""

    @abstractmethod
    def jacobian(self, state: ControlState) -> np.ndarray:
        """``J = dX/dq``, (m, N)."""

    @abstractmethod
    def jacobian_dot_qdot(self, state: ControlState) -> np.ndarray:
        """``J-dot qd``, (m,)."""

    def activation(self, state: ControlState) -> np.ndarray | None:
        """Per-row activation in [0, 1]; None means fully active (the common case)."""
        return None

    def hold_reference(self, state: ControlState) -> Reference:
        """The reference that holds the current value (used when none is given)."""
        if self.fixed_reference is not None:
            return self.fixed_reference
        z = np.zeros(self.dim)
        return Reference(self.value(state).copy(), z, z.copy())

    def reference(
        self, state: ControlState, setpoint: Mapping[str, tuple[float, float, float]]
    ) -> Reference | None:
        """This task's reference from a setpoint (name -> (pos, vel, acc)); None if the
        setpoint does not name all of the task's coordinates."""
        if self.fixed_reference is not None:
            return self.fixed_reference
        try:
            rows = [setpoint[c] for c in self.coordinates]
        except KeyError:
            return None
        arr = np.array(rows, dtype=float)  # (m, 3)
        return Reference(arr[:, 0], arr[:, 1], arr[:, 2])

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

    def evaluate(self, state: ControlState, ref: Reference) -> TaskTerms:
        """All the stack needs, in one call (tasks with shared geometry override it)."""
        J = self.jacobian(state)
        return TaskTerms(
            J,
            self.jacobian_dot_qdot(state),
            self.acceleration_reference(state, ref, J),
            self.error(state, ref),
            self.activation(state),
        )
