"""Parameter specifications and validation: the one parameter mechanism.

Pure Python (numpy for type checks).  Every parameter is declared once with its
type, default, description (with its unit), range and whether it is read-only.
Nodes turn a :class:`ParamSpec` into a ROS ``ParameterDescriptor``
(:mod:`arm_msgs_py.ros_params`, the only ROS adapter); the core validates a flat
mapping of dotted names (as a ROS parameter file or ``ros2 param set`` gives
them) against the same specs, so a value is accepted or rejected with the same
reason everywhere.

A node's whole table is a :class:`NodeParameters`: its specs and the function
that builds the node's core objects from validated values (which is where
values that must fit together are checked).  Every bad value, anywhere, is a
:class:`ParamError`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from arm_msgs_py.paramtypes import make_values, values_class

__all__ = [
    "did_you_mean",
    "flatten",
    "TYPES",
    "NodeParameters",
    "ParamError",
    "ParamSpec",
    "check_params",
    "defaults",
]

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

# the spellings of a non-finite number that YAML reads as text (nan, inf, -infinity, ...)
NOT_FINITE = frozenset({"nan", "inf", "infinity"})

# the parameters rclpy itself declares on every node
ROS_PARAMETERS = frozenset({"use_sim_time"})


class ParamError(ValueError):
    """A parameter value is invalid; the message names the parameter and says why.

    The one error type for a bad value: the control core's typed errors
    (``InvalidGain``, ``UnknownTask``, ...) and scenario file errors subclass it.
    """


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
    # an array of one value per joint of the arm: "each" (exactly that many), or
    # "each_or_none" (that many, or [] for the description's meaning of none)
    per_joint: str | None = None

    def __post_init__(self) -> None:
        if self.per_joint not in (None, "each", "each_or_none"):
            raise ValueError(f"{self.name}: per_joint must be 'each' or 'each_or_none'")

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
        if isinstance(v, str) and v.strip().lower().lstrip("+-.") in NOT_FINITE:
            # what `-p kp:=nan` or `ros2 param set ... kp inf` give: YAML reads them as text
            raise ParamError(f"{name}: must be finite, got {v!r}")
        if isinstance(v, (bool, np.bool_)) or not isinstance(
            v, (int, float, np.integer, np.floating)
        ):
            raise ParamError(f"{name}: expected a number, got {v!r}")
        if t == "integer":
            if not math.isfinite(float(v)) or float(v) != int(v):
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
    """``{name: default}`` of the specs."""
    return {s.name: s.default for s in specs}


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings to dotted names: ``{"arm": {"gravity": 9.81}} -> {"arm.gravity": 9.81}``."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def did_you_mean(name: str, known) -> str:
    """``; did you mean 'x'?`` for the closest of ``known`` to ``name`` ('' if none is)."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def check_params(
    specs: tuple[ParamSpec, ...], values: Mapping[str, Any], strict: bool = True
) -> dict[str, Any]:
    """Defaults overridden by ``values``, each checked against its spec.

    With ``strict``, a name that no spec declares is an error (a mistyped field
    in a scenario file must not be silently ignored).  Every problem is reported at
    once, one per line: each unknown name with a "did you mean", each bad value.
    """
    out, problems, _ = _checked(specs, values, strict)
    if problems:
        raise ParamError("\n".join(problems))
    return out


def _checked(
    specs: tuple[ParamSpec, ...], values: Mapping[str, Any], strict: bool
) -> tuple[dict[str, Any], list[str], frozenset[str]]:
    """(the values that passed over the defaults, every problem, the names of the bad
    values)."""
    by_name = {s.name: s for s in specs}
    problems = []
    bad: set[str] = set()
    if strict:
        for k in sorted(k for k in values if k not in by_name and k not in ROS_PARAMETERS):
            problems.append(f"unknown parameter {k!r}{did_you_mean(k, by_name)}")
    out = defaults(specs)
    for k, v in values.items():
        if k in by_name:
            try:
                out[k] = by_name[k].check(v)
            except ParamError as exc:
                problems.append(str(exc))
                bad.add(k)
    return out, problems, frozenset(bad)


@dataclass(frozen=True)
class NodeParameters:
    """The parameter table of one node: ``specs`` and ``build``.

    ``build(values)`` makes the node's core objects from validated values and
    raises ParamError where values do not fit together (an arm whose arrays
    differ in length, a task that needs an obstacle, ...); ``joints(values)``
    says how many arm joints the node is configured for (None: it does not
    care), so a scenario can check that its nodes agree.  ``cross_check(specs,
    values, given)`` lists the problems of values that must fit together (every
    one, before ``build`` stops at the first): ``given``, the names set (not defaulted);
    ``bad``, those whose values failed (left out of ``values``: their defaults there).
    """

    node: str
    specs: tuple[ParamSpec, ...]
    build: Callable[[Mapping[str, Any]], Any] | None = None
    joints: Callable[[Mapping[str, Any]], int] | None = None
    cross_check: Callable[..., list[str]] | None = None
    names: frozenset[str] = field(init=False)
    Values: type = field(init=False, repr=False)  # the typed, frozen values (paramtypes)

    def __post_init__(self) -> None:
        names = [s.name for s in self.specs]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"{self.node}: parameter(s) {twice} declared twice")
        object.__setattr__(self, "names", frozenset(names))
        object.__setattr__(self, "Values", values_class(self.node, self.specs))

    def values(self, checked: Mapping[str, Any]) -> Any:
        """The typed, frozen :attr:`Values` of values :meth:`check` returned (or of a
        node's declared parameters): attributes, nested by dotted name."""
        return make_values(self.Values, checked)

    def check(self, values: Mapping[str, Any], strict: bool = True) -> dict[str, Any]:
        """Defaults overridden by ``values``, each checked (see :func:`check_params`);
        every problem on its own line, prefixed with the node's name, the
        :attr:`cross_check` ones among them."""
        out, problems, bad = _checked(self.specs, values, strict)
        if self.cross_check is not None:
            problems += self.cross_check(self.specs, out, frozenset(values), bad)
        if problems:
            raise ParamError("\n".join(f"{self.node}: {line}" for line in problems))
        return out

    def validate(self, values: Mapping[str, Any], strict: bool = True) -> Any:
        """Check every value, then build the core objects (ParamError with the reason)."""
        return self.build_checked(self.check(values, strict))

    def build_checked(self, checked: Mapping[str, Any]) -> Any:
        """Build the core objects from values :meth:`check` returned."""
        if self.build is None:
            return checked
        try:
            return self.build(checked)
        except ParamError as exc:
            raise ParamError(f"{self.node}: {exc}") from exc
