"""Parameter values between ROS and Foxglove: the native value of a ROS ParameterValue, a
ROS ParameterValue of a value in a parameter's current type, and the Foxglove parameter of
a value."""

from __future__ import annotations

from typing import Any

from foxglove import Parameter, ParameterType
from rcl_interfaces.msg import ParameterType as RosType
from rcl_interfaces.msg import ParameterValue

__all__ = ["fox_parameter", "ros_value", "to_ros_value"]


def ros_value(v: ParameterValue) -> Any:
    """The native Python value of a ROS ParameterValue (None if unset)."""
    t = v.type
    if t == RosType.PARAMETER_BOOL:
        return bool(v.bool_value)
    if t == RosType.PARAMETER_INTEGER:
        return int(v.integer_value)
    if t == RosType.PARAMETER_DOUBLE:
        return float(v.double_value)
    if t == RosType.PARAMETER_STRING:
        return str(v.string_value)
    if t == RosType.PARAMETER_BYTE_ARRAY:
        return bytes(v.byte_array_value)
    if t == RosType.PARAMETER_BOOL_ARRAY:
        return [bool(x) for x in v.bool_array_value]
    if t == RosType.PARAMETER_INTEGER_ARRAY:
        return [int(x) for x in v.integer_array_value]
    if t == RosType.PARAMETER_DOUBLE_ARRAY:
        return [float(x) for x in v.double_array_value]
    if t == RosType.PARAMETER_STRING_ARRAY:
        return [str(x) for x in v.string_array_value]
    return None


def to_ros_value(value: Any, like: int) -> ParameterValue:
    """A ROS ParameterValue of ``value`` in the type ``like`` (the parameter's current
    type), so that a 2 typed in Foxglove sets a double parameter to 2.0.  ValueError if
    the value does not fit the type."""
    v = ParameterValue(type=like)
    try:
        if like == RosType.PARAMETER_BOOL:
            if not isinstance(value, bool):
                raise ValueError
            v.bool_value = value
        elif like == RosType.PARAMETER_INTEGER:
            if isinstance(value, bool) or float(value) != int(value):
                raise ValueError
            v.integer_value = int(value)
        elif like == RosType.PARAMETER_DOUBLE:
            if isinstance(value, bool):
                raise ValueError
            v.double_value = float(value)
        elif like == RosType.PARAMETER_STRING:
            v.string_value = str(value)
        elif like == RosType.PARAMETER_BOOL_ARRAY:
            v.bool_array_value = [bool(x) for x in value]
        elif like == RosType.PARAMETER_INTEGER_ARRAY:
            v.integer_array_value = [int(x) for x in value]
        elif like == RosType.PARAMETER_DOUBLE_ARRAY:
            v.double_array_value = [float(x) for x in value]
        elif like == RosType.PARAMETER_STRING_ARRAY:
            if isinstance(value, str):
                raise ValueError
            v.string_array_value = [str(x) for x in value]
        else:
            raise ValueError
    except (TypeError, ValueError):
        raise ValueError(f"{value!r} does not fit the parameter's type {like}") from None
    return v


def fox_parameter(name: str, value: Any) -> Parameter:
    """The Foxglove parameter of a native value (floats typed as such)."""
    if isinstance(value, float):
        return Parameter(name, value=value, type=ParameterType.Float64)
    if isinstance(value, list) and value and all(isinstance(x, float) for x in value):
        return Parameter(name, value=value, type=ParameterType.Float64Array)
    return Parameter(name, value=value)
