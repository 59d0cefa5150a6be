"""The Foxglove bridge's parameter table (:data:`FOXGLOVE_BRIDGE`) and the capabilities a
client may be given."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from arm_msgs_py.names import check_namespace
from arm_msgs_py.paramspec import NodeParameters, ParamError, ParamSpec
from arm_msgs_py.sources import GRAPH_ID, check_graph_id

__all__ = [
    "BRIDGE_CAPABILITIES",
    "FOXGLOVE_BRIDGE",
]

# what a Foxglove client may do through the bridge (its capabilities parameter)
BRIDGE_CAPABILITIES = ("assets", "client_publish", "parameters", "time")


def _check_bridge(p: Mapping[str, Any]) -> Any:
    check_graph_id(p["graph_id"])
    for key in ("topics", "client_topics"):
        bad = [t for t in p[key] if not t.startswith("/")]
        if bad:
            raise ParamError(f"{key}: expected absolute topic names (/...), got {bad}")
    for ns in p["namespaces"]:
        try:
            check_namespace(ns)
        except ValueError as exc:
            raise ParamError(f"namespaces: {exc}") from None
    unknown = [c for c in p["capabilities"] if c not in BRIDGE_CAPABILITIES]
    if unknown:
        raise ParamError(f"capabilities: unknown {unknown}; known: {list(BRIDGE_CAPABILITIES)}")
    bad = [w for w in p["writable_parameters"] if "." not in w]
    if bad:
        raise ParamError(f"writable_parameters: patterns of <node>.<param> (fnmatch), got {bad}")
    return FOXGLOVE_BRIDGE.values(p)  # typed and frozen


FOXGLOVE_BRIDGE = NodeParameters(
    "foxglove_bridge",
    (
        GRAPH_ID,
        ParamSpec(
            "port",
            "integer",
            8765,
            "TCP port of the Foxglove WebSocket server (0: any free port, logged)",
            low=0,
            high=65535,
            read_only=True,
        ),
        ParamSpec(
            "host",
            "string",
            "127.0.0.1",
            "address to listen on (0.0.0.0: every interface)",
            read_only=True,
        ),
        ParamSpec(
            "topics",
            "string_array",
            [],
            "topics to offer; [] = every topic of the graph, including those that appear later",
            read_only=True,
        ),
        ParamSpec(
            "namespaces",
            "string_array",
            [],
            "the graphs to show, by namespace (/left: its topics, nodes and parameters, "
            "shown as left/<node>.<param>); [] = every graph on the domain",
            read_only=True,
        ),
        ParamSpec(
            "max_rate",
            "double",
            100.0,
            "relay each topic's newest message this often [Hz] (0: every message; a viewer "
            "needs tens a second, and taking every message of a 1 kHz graph costs CPU the "
            "graph needs)",
            low=0.0,
            high=10000.0,
            read_only=True,
        ),
        ParamSpec(
            "discovery_period",
            "double",
            0.5,
            "how often new topics and nodes are looked for [s]",
            low=0.05,
            high=60.0,
            read_only=True,
        ),
        ParamSpec(
            "client_topics",
            "string_array",
            ["/arm/goal", "/arm/joint_trajectory"],
            "the topics a client may publish into ROS (anything else it advertises is refused: "
            "a client must not command torques or fake states)",
            read_only=True,
        ),
        ParamSpec(
            "writable_parameters",
            "string_array",
            ["controller.*", "trajectory.*"],
            "patterns (fnmatch) of <node>.<param> a client may set; the others are shown read-only",
            read_only=True,
        ),
        ParamSpec(
            "capabilities",
            "string_array",
            list(BRIDGE_CAPABILITIES),
            "what a client may do: assets (fetch the mesh files the robot's URDF on "
            "/robot_description names), client_publish, parameters (get and set), time; "
            "[time] is a read-only viewer",
            read_only=True,
        ),
        ParamSpec(
            "max_client_message_bytes",
            "integer",
            65536,
            "a client message larger than this is dropped (a goal is under 100 bytes)",
            low=64,
            high=2**24,
            read_only=True,
        ),
        ParamSpec(
            "max_client_rate",
            "double",
            10.0,
            "client messages per second each client channel may publish into ROS, in bursts of "
            "a second's worth; more are dropped (a flooding client cannot starve the graph)",
            low=0.1,
            high=10000.0,
            read_only=True,
        ),
    ),
    _check_bridge,
)
