"""bringup's section of a scenario file (:data:`BRINGUP`; bringup is not a ROS node) and its
timed parameter changes (:class:`ParameterChange`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

from arm_msgs_py.paramspec import NodeParameters, ParamError, ParamSpec

__all__ = [
    "BRINGUP",
    "ParameterChange",
    "parse_parameter_change",
]


class ParameterChange(NamedTuple):
    """One entry of ``bringup.set_parameters``: at sim time ``t`` [s], set ``node``'s
    parameter ``name`` to ``value`` (as ``ros2 param set node name value`` would)."""

    t: float
    node: str
    name: str
    value: Any


def parse_parameter_change(entry: str) -> ParameterChange:
    """``"T NODE NAME VALUE"`` (VALUE in YAML, as ros2 param set takes it); ParamError
    with the expected form."""
    import yaml

    form = (
        "expected 'T NODE NAME VALUE' (sim time [s], node, parameter, YAML value), e.g. "
        "'1.5 controller task_stack [operational, posture]'"
    )
    parts = str(entry).split(maxsplit=3)
    if len(parts) != 4:
        raise ParamError(f"set_parameters: {entry!r}: {form}")
    try:
        t = float(parts[0])
        value = yaml.safe_load(parts[3])
    except (ValueError, yaml.YAMLError) as exc:
        raise ParamError(f"set_parameters: {entry!r}: {form} ({exc})") from exc
    if not (math.isfinite(t) and t >= 0.0):
        raise ParamError(f"set_parameters: {entry!r}: the time must be finite and >= 0 [s]")
    return ParameterChange(t, parts[1], parts[2], value)


def _check_bringup(p: Mapping[str, Any]) -> dict[str, Any]:
    if not math.isfinite(p["duration"]):
        raise ParamError(f"duration: must be finite [s], got {p['duration']!r}")
    out = dict(p)
    out["set_parameters"] = sorted(
        (parse_parameter_change(e) for e in p["set_parameters"]), key=lambda c: c.t
    )
    return out


# bringup reads its own section of a scenario file (it is not a ROS node)
BRINGUP = NodeParameters(
    "bringup",
    (
        ParamSpec(
            "duration",
            "double",
            5.0,
            "sim time to run the scenario for [s]",
            low=1e-6,
        ),
        ParamSpec(
            "set_parameters",
            "string_array",
            [],
            "parameter changes at set sim times, each 'T NODE NAME VALUE' (a YAML value), "
            "sent as ros2 param set sends them when /clock reaches T: e.g. '1.5 controller "
            "task_stack [operational, posture]' (a drill); checked against the node's table",
        ),
    ),
    _check_bringup,
)
