"""Typed errors of the control core; all are ValueErrors with a reason a user can act on."""

from __future__ import annotations

__all__ = ["ConfigError", "InvalidGain", "UnknownCoordinate", "UnknownTask"]


class ConfigError(ValueError):
    """A configuration value (parameter, scenario field) is invalid; the message names it."""


class InvalidGain(ConfigError):
    """A gain is negative, non-finite or out of its range."""


class UnknownTask(ConfigError):
    """A task name that the registry does not know."""


class UnknownCoordinate(ConfigError):
    """A coordinate name that is not joint1..N, theta, x or y."""
