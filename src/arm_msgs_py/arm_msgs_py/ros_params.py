"""ParamSpecs as ROS parameters: descriptors, start-up validation, set-parameters callback.

Numbers are declared with dynamic typing so ``kp: 400`` in a file or
``ros2 param set /controller tasks.joint.kp 100`` (an integer) is accepted as
the double it means; every value, whatever its wire type, then goes through the
same :meth:`ParamSpec.check` the core uses, and a rejected value comes back to
the caller with its reason.  A change is applied as a whole or not at all.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.node import Node
from std_msgs.msg import String

from arm_msgs_py import names, qos
from arm_msgs_py.configuration import configuration_text
from arm_msgs_py.paramspec import ROS_PARAMETERS, ParamError, ParamSpec, did_you_mean
from arm_msgs_py.ros_qos import profile

__all__ = [
    "ConfigurationPublisher",
    "UndeclaredParameter",
    "declare_specs",
    "descriptor",
    "plain",
    "unknown_parameters",
]

_STATIC_TYPES = {
    "bool": ParameterType.PARAMETER_BOOL,
    "string": ParameterType.PARAMETER_STRING,
    "bool_array": ParameterType.PARAMETER_BOOL_ARRAY,
    "string_array": ParameterType.PARAMETER_STRING_ARRAY,
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    constraints = []
    if spec.low is not None or spec.high is not None:
        constraints.append(
            f"range [{spec.low if spec.low is not None else '-inf'}, {spec.high if spec.high is not None else 'inf'}]"
        )
    if spec.choices:
        constraints.append(f"one of {list(spec.choices)}")
    d = ParameterDescriptor(
        name=spec.name,
        description=spec.description,
        additional_constraints="; ".join(constraints),
        read_only=spec.read_only,
    )
    if spec.type in _STATIC_TYPES:
        d.type = _STATIC_TYPES[spec.type]
    elif spec.type.endswith("_array") and not spec.default:
        pass  # an empty default is declared by its type (rclpy cannot type [] dynamically)
    else:  # numbers: accept ints for doubles, check ourselves
        d.dynamic_typing = True
        if spec.type == "double" and spec.low is not None and spec.high is not None:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high))
            ]
        if spec.type == "integer" and spec.low is not None and spec.high is not None:
            d.integer_range = [
                IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)
            ]
    return d


def plain(value: Any) -> Any:
    """A parameter value as plain Python (array.array and numpy to lists)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return list(value)
    return value


def unknown_parameters(
    given: Collection[str], specs: Sequence[ParamSpec], others: Collection[str] = ()
) -> list[str]:
    """One line per name in ``given`` that no spec declares (nor ``others``: the other
    nodes' names, which a ``/**`` section gives every node), with a "did you mean"."""
    mine = [s.name for s in specs]
    lines = []
    for name in sorted(set(given) - set(mine) - set(ROS_PARAMETERS) - set(others)):
        lines.append(
            f"{name!r} is not a parameter of this node (ignored){did_you_mean(name, mine)}"
        )
    return lines


def declare_specs(
    node: Node,
    specs: Sequence[ParamSpec],
    apply: Callable[[dict[str, Any]], None] | None = None,
    others: Collection[str] | Callable[[], Collection[str]] | None = None,
) -> dict[str, Any]:
    """Declare every spec on ``node``; return the validated start-up values.

    ``apply(changes)`` is called from the set-parameters callback with the
    checked new values; it may raise ValueError to reject the whole change (the
    reason goes back to the caller).  Start-up values that fail their spec raise
    ParamError naming the parameter.  With ``others`` (the names every other node
    declares), each given parameter the node does not declare is warned about by
    its full name with a "did you mean" (ROS itself ignores it silently), and a
    node given no parameters at all says it runs on its defaults (``others`` may be a
    function: then the check runs once the node spins, off its start-up).
    """
    if others is not None:
        given = set(getattr(node, "_parameter_overrides", {}))

        def check_given() -> None:
            log = node.get_logger()
            names = others() if callable(others) else others
            for line in unknown_parameters(given, specs, names):
                log.warning(f"/{node.get_name()}: parameter {line}")
            if not given - set(ROS_PARAMETERS):
                log.warning(
                    f"/{node.get_name()}: no parameters given, running on the defaults (give "
                    "it a scenario: --ros-args --params-file config/scenarios/<scenario>.yaml)"
                )

        if callable(others):  # once the node runs: finding every node's names takes time
            timer = None

            def once() -> None:
                timer.cancel()
                node.destroy_timer(timer)
                check_given()

            # a steady clock: with use_sim_time a ROS timer would wait for /clock
            timer = node.create_timer(0.0, once, clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            check_given()
    by_name = {s.name: s for s in specs}
    values = {}
    for spec in specs:
        default = spec.default
        if spec.type.endswith("_array") and not default:
            # an empty default has no type; declare it by its type so it can be set
            kind = _empty_array_type(spec)
            value = node.declare_parameter(spec.name, kind, descriptor(spec)).value
            if value is None:
                # not given: the empty array of its type, so that a get (ros2 param get,
                # dump) answers it; rclpy would leave it uninitialized, and a set of it is
                # refused where it is read-only, so it goes in as declare_parameter puts it
                from rclpy.parameter import Parameter

                node._parameters[spec.name] = Parameter(spec.name, kind, [])
        else:
            value = node.declare_parameter(spec.name, default, descriptor(spec)).value
        values[spec.name] = spec.check(plain(value) if value is not None else [])

    def on_set(params) -> SetParametersResult:
        changes = {}
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue  # use_sim_time and other rclpy parameters
            try:
                changes[p.name] = spec.check(plain(p.value) if p.value is not None else [])
            except ParamError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if changes and apply is not None:
            try:
                apply(changes)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True, reason="")

    def coerce(params):
        """Keep declared doubles doubles when set with an integer (``kp 100``); refuse a
        name the node does not have, by name, with the closest one (rclpy's own refusal
        names none)."""
        from rclpy.parameter import Parameter

        out = []
        for p in params:
            spec = by_name.get(p.name)
            if spec is None and not node.has_parameter(p.name):
                raise UndeclaredParameter(node.get_name(), p.name, by_name)
            v = p.value
            if (
                spec is not None
                and spec.type == "double"
                and isinstance(v, int)
                and not isinstance(v, bool)
            ):
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(v))
            elif (
                spec is not None
                and spec.type == "double_array"
                and p.type_ == Parameter.Type.INTEGER_ARRAY
            ):
                p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in v])
            out.append(p)
        return out

    node.add_pre_set_parameters_callback(coerce)
    node.add_on_set_parameters_callback(on_set)
    return values


class UndeclaredParameter(ParameterNotDeclaredException):
    """A set of a name the node does not declare: the reason a caller (``ros2 param set``,
    a Foxglove panel) gets back names it and the closest declared name."""

    def __init__(self, node: str, name: str, known: Collection[str]) -> None:
        super().__init__([name])
        self.text = f"/{node} has no parameter {name!r}{did_you_mean(name, known)}"

    def __str__(self) -> str:
        return self.text


def _empty_array_type(spec: ParamSpec):
    from rclpy.parameter import Parameter

    return {
        "double_array": Parameter.Type.DOUBLE_ARRAY,
        "integer_array": Parameter.Type.INTEGER_ARRAY,
        "string_array": Parameter.Type.STRING_ARRAY,
        "bool_array": Parameter.Type.BOOL_ARRAY,
    }[spec.type]


class ConfigurationPublisher:
    """Publishes a node's parameters on ``/arm/configuration`` (latched; see
    :mod:`arm_msgs_py.configuration`): :meth:`publish` once started, and again with
    the changes after each one it accepted.  ``stamp_ns()``: the node's sim time."""

    def __init__(
        self,
        node: Node,
        values: Mapping[str, Any],
        stamp_ns: Callable[[], int] | None = None,
        graph: str = "",
    ) -> None:
        self.node = node
        self.graph = graph  # the graph's identity, for those who tell graphs apart
        host = socket.gethostname()
        self.sender = f"{node.get_fully_qualified_name()} (pid {os.getpid()} on {host})"
        self.values = dict(values)
        self.stamp_ns = stamp_ns or (lambda: node.get_clock().now().nanoseconds)
        self.pub = node.create_publisher(
            String, names.local(names.CONFIGURATION), profile(qos.CONFIGURATION)
        )

    def publish(self, changes: Mapping[str, Any] | None = None) -> None:
        if changes:
            self.values.update(changes)
        text = configuration_text(
            self.node.get_name(), self.stamp_ns(), self.values, self.graph, self.sender
        )
        self.pub.publish(String(data=text))
