"""A node's configuration as a message (pure: no ROS import).

Every node of the graph publishes its parameters on ``/arm/configuration``
(``std_msgs/String``, reliable, transient local) when it starts and after
every change it accepts, as YAML::

    node: controller
    stamp_ns: 80000000000        # sim time of the change
    parameters: {task_stack: [orientation, posture], tasks.posture.kp: 25.0, ...}
    graph: 3f9a0c1e               # the graph's identity (arm_msgs_py.sources), if any
    sender: /controller (pid 4242 on lab-pc)

A recorder, started with the graph or by hand later, records them (transient
local: it gets each node's newest one when it joins), so a bag says what ran
when: ``analyze`` splits a run into segments by the controller's stack and
gains, and takes the arm, the world and the trajectory from the bag itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import yaml

from arm_msgs_py.names import CONFIGURATION
from arm_msgs_py.parse import MessageError

__all__ = ["Configuration", "configuration_text", "parse_configuration"]


class Configuration(NamedTuple):
    node: str
    stamp_ns: int  # sim time of the change [ns]
    parameters: dict[str, Any]
    graph: str = ""  # the graph's identity ("": none)
    sender: str = ""  # the node, its process and host


def _plain(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return value.tolist()
    return value


def configuration_text(
    node: str, stamp_ns: int, parameters: Mapping[str, Any], graph: str = "", sender: str = ""
) -> str:
    """The YAML text of a node's configuration message."""
    doc = {
        "node": str(node),
        "stamp_ns": int(stamp_ns),
        "parameters": {str(k): _plain(v) for k, v in sorted(parameters.items())},
    }
    if graph:
        doc["graph"] = str(graph)
    if sender:
        doc["sender"] = str(sender)
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


def parse_configuration(text: str, topic: str = CONFIGURATION) -> Configuration:
    """A configuration message's text back (MessageError if it is not one)."""
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise MessageError(f"{topic}: not YAML ({exc})") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("parameters"), dict):
        raise MessageError(f"{topic}: expected a mapping with node, stamp_ns and parameters")
    node, stamp = doc.get("node"), doc.get("stamp_ns")
    if not isinstance(node, str) or not isinstance(stamp, int) or isinstance(stamp, bool):
        raise MessageError(f"{topic}: node must be a string and stamp_ns an integer")
    graph, sender = doc.get("graph", ""), doc.get("sender", "")
    if not isinstance(graph, str) or not isinstance(sender, str):
        raise MessageError(f"{topic}: graph and sender must be strings")
    return Configuration(node, stamp, dict(doc["parameters"]), graph, sender)
