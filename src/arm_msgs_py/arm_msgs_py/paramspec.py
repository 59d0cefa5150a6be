"""Parameter specifications: one declaration per parameter, shared by core and nodes.

Pure Python (numpy for type checks).  Every parameter is declared once with its
type, default, description (with its unit), range and whether it is read-only.
Nodes turn a :class:`ParamSpec` into a ROS ``ParameterDescriptor``
(:mod:`arm_msgs_py.params`); the core validates a flat mapping of dotted names
(as a ROS parameter file or ``ros2 param set`` gives them) against the same
specs, so a value is accepted or rejected with the same reason everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["TYPES", "ParamError", "ParamSpec", "check_params", "defaults"]

TYPES = (
    "bool",
    "integer",
    "double",
    "string",
    "bool_array",
    "integer_array",
    "double_array",
    "string_array",
)


class ParamError(ValueError):
    """A parameter value is invalid; the message names the parameter and says why."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``name`` (dotted), ``type`` (one of TYPES), ``default``,
    ``description`` (with its unit), optional inclusive ``low``/``high`` bounds
    (for arrays: every element), ``choices`` for strings, ``read_only``."""

    name: str
    type: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    def check(self, value: Any) -> Any:
        """The value converted to this type, or ParamError naming the parameter."""
        t = self.type
        name = self.name
        if t.endswith("_array"):
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
                raise ParamError(f"{name}: expected a list ({t}), got {value!r}")
            items = [
                self._scalar(t[: -len("_array")], v, f"{name}[{i}]") for i, v in enumerate(value)
            ]
            return items
        return self._scalar(t, value, name)

    def _scalar(self, t: str, v: Any, name: str) -> Any:
        if t == "bool":
            if not isinstance(v, (bool, np.bool_)):
                raise ParamError(f"{name}: expected true or false, got {v!r}")
            return bool(v)
        if t == "string":
            if not isinstance(v, str):
                raise ParamError(f"{name}: expected a string, got {v!r}")
            if self.choices is not None and v not in self.choices:
                raise ParamError(f"{name}: must be one of {list(self.choices)}, got {v!r}")
            return v
        if isinstance(v, (bool, np.bool_)) or not isinstance(
            v, (int, float, np.integer, np.floating)
        ):
            raise ParamError(f"{name}: expected a number, got {v!r}")
        if t == "integer":
            if float(v) != int(v):
                raise ParamError(f"{name}: expected an integer, got {v!r}")
            x = int(v)
        else:
            x = float(v)
            if not math.isfinite(x):
                raise ParamError(f"{name}: must be finite, got {v!r}")
        if self.low is not None and x < self.low:
            raise ParamError(f"{name}: must be >= {self.low:g}, got {v!r}")
        if self.high is not None and x > self.high:
            raise ParamError(f"{name}: must be <= {self.high:g}, got {v!r}")
        return x


def defaults(specs: tuple[ParamSpec, ...]) -> dict[str, Any]:
    return {s.name: s.default for s in specs}


def check_params(
    specs: tuple[ParamSpec, ...], values: Mapping[str, Any], strict: bool = True
) -> dict[str, Any]:
    """Defaults overridden by ``values``, each checked against its spec.

    With ``strict``, a name that no spec declares is an error (a mistyped field
    in a scenario file must not be silently ignored).
    """
    by_name = {s.name: s for s in specs}
    if strict:
        unknown = sorted(k for k in values if k not in by_name and k != "use_sim_time")
        if unknown:
            raise ParamError(f"unknown parameter(s) {unknown}; known: {sorted(by_name)}")
    out = defaults(specs)
    for k, v in values.items():
        if k in by_name:
            out[k] = by_name[k].check(v)
    return out
