"""The declared registry of the graph's nodes (entry points, as ament_python installs them).

Each package lists its nodes in its setup.py under two entry-point groups:

* ``arm.parameters``: ``<node> = <module>:<NodeParameters>``, the node's pure
  parameter table (no ROS import), for validating scenarios;
* ``arm.nodes``: ``<node> = <module>:<Node class>``, for running nodes in one
  process (``bringup --in-process``).  The package that declares a node is the
  one ``ros2 run <package> <node>`` starts it from.

Dependencies point one way (messages -> sim -> control), so arm_sim's bringup
finds arm_control's nodes here, never by importing module names.
"""

from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points

from arm_msgs_py.paramspec import NodeParameters, ParamError

__all__ = [
    "NODES_GROUP",
    "PARAMETERS_GROUP",
    "all_parameter_names",
    "node_class",
    "node_package",
    "node_parameters",
]

PARAMETERS_GROUP = "arm.parameters"
NODES_GROUP = "arm.nodes"


def _entries(group: str) -> dict[str, EntryPoint]:
    return {ep.name: ep for ep in entry_points(group=group)}


def node_parameters(required: tuple[str, ...] = ()) -> dict[str, NodeParameters]:
    """``{node: NodeParameters}`` of every registered node; ParamError naming what is
    missing if a ``required`` node is not registered."""
    entries = _entries(PARAMETERS_GROUP)
    missing = [n for n in required if n not in entries]
    if missing:
        raise ParamError(
            f"no parameter table registered for node(s) {missing} (entry-point group "
            f"{PARAMETERS_GROUP!r}; registered: {sorted(entries)}): is the workspace built "
            "(make setup / colcon build)?"
        )
    out = {}
    for name, ep in entries.items():
        table = ep.load()
        if not isinstance(table, NodeParameters):
            raise TypeError(f"entry point {ep.value} ({PARAMETERS_GROUP}) is not NodeParameters")
        out[name] = table
    return out


def all_parameter_names() -> frozenset[str]:
    """Every parameter name some registered node declares (what a ``/**`` section may
    hold)."""
    return frozenset().union(*(t.names for t in node_parameters().values()))


def _node_entry(name: str) -> EntryPoint:
    entries = _entries(NODES_GROUP)
    if name not in entries:
        raise ParamError(
            f"no node {name!r} registered (entry-point group {NODES_GROUP!r}; registered: "
            f"{sorted(entries)}): is the workspace built (make setup / colcon build)?"
        )
    return entries[name]


def node_package(name: str) -> str:
    """The package that declares node ``name`` (where ``ros2 run`` finds it)."""
    ep = _node_entry(name)
    return ep.dist.name.replace("-", "_") if ep.dist is not None else ep.module.split(".")[0]


def node_class(name: str):
    """The Node class of ``name`` (imports rclpy)."""
    return _node_entry(name).load()
