"""The nodes this process runs itself: composed, or every node in one process."""

from __future__ import annotations

from arm_control.composition import Composition
from arm_sim.registry import node_class

__all__ = ["composed_nodes", "in_process_nodes"]


def composed_nodes() -> list:
    """The simulator and the controller of a ``--composed`` run, the controller's loop in
    the simulator's tick (:mod:`arm_control.composition`), built through the registry."""
    composition = Composition()
    sim = node_class("simulator")(path=composition.commands)
    try:
        ctl = node_class("controller")(path=composition.states)
    except Exception:
        sim.destroy_node()
        raise
    if not composition.complete:  # each node opens its side as it is built
        ctl.destroy_node()
        sim.destroy_node()
        raise RuntimeError("composed: the simulator and the controller did not both open")
    return [ctl, sim]


def in_process_nodes(names: list[str]) -> list:
    """Every node of the run, each on its own DDS path, in this process."""
    nodes = []
    try:
        for name in names:
            nodes.append(node_class(name)())
    except Exception:
        for node in nodes:
            node.destroy_node()
        raise
    return nodes
