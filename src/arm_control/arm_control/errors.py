"""Typed errors of the control core.  Each is a :class:`~arm_msgs_py.paramspec.ParamError`
(the one error type for a bad value) with a reason a user can act on."""

from __future__ import annotations

from arm_msgs_py.paramspec import ParamError

__all__ = ["InvalidGain", "ParamError", "StackError", "UnknownCoordinate", "UnknownTask"]


class StackError(ArithmeticError):
    """The stack cannot be evaluated for this state (a mass matrix that is not
    positive definite, a non-finite torque).  The
    controller then commands its fallback torque instead; it never reaches a callback."""


class InvalidGain(ParamError):
    """A gain is negative, non-finite or out of its range."""


class UnknownTask(ParamError):
    """A task name that the registry does not know."""


class UnknownCoordinate(ParamError):
    """A coordinate name that is not joint1..N, theta, x or y."""
