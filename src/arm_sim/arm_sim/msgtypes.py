"""Message types by name, for the nodes that take any topic raw (recorder, Foxglove
bridge): the rclpy message class of ``pkg/msg/Type``, and whether a serialized
message of that type starts with a stamp (:func:`arm_msgs_py.cdr.header_stamp_ns`
reads it) or not (a MarkerArray starts with a sequence: reading a stamp there gives
nonsense, not an error)."""

from __future__ import annotations

import importlib

__all__ = ["STAMP_TYPES", "message_class", "starts_with_stamp"]

# a message whose first field is one of these begins with int32 sec, uint32 nanosec
STAMP_TYPES = frozenset({"std_msgs/msg/Header", "builtin_interfaces/msg/Time"})


def message_class(msgtype: str):
    """The rclpy class of ``pkg/msg/Type`` (ImportError or AttributeError if unknown)."""
    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def starts_with_stamp(typestore, msgtype: str) -> bool:
    """Whether ``msgtype``'s first field is a std_msgs/Header or a Time, from its
    definition in ``typestore`` (a rosbags type store)."""
    fields = typestore.fielddefs[msgtype][1]
    if not fields:
        return False
    _, (_, detail) = fields[0]
    return detail in STAMP_TYPES
