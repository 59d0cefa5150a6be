"""Which graph the Foxglove bridge shows in each namespace (:class:`BridgeGraphs`): a
view shows one graph per namespace, as a bag holds one (:mod:`arm_msgs_py.graph_filter`).

The graph of the bridge's own namespace is its ``graph_id`` (bringup gives it the run's),
or the first one heard there; in another namespace, the first one heard.  Another graph's
states and commands (a stray simulator on the domain, in the same namespace) are never
relayed, nor a stamped message over a second from the graph's newest state; each refused
sender is named once.  The time rule starts with the first state the bridge takes in
that namespace: while a client subscribes to any topic of a namespace the bridge also
reads its states (at ``max_rate``, relayed only to a client subscribed to them).
"""

from __future__ import annotations

from arm_msgs_py import names
from arm_msgs_py.graph_filter import GraphFilter, configuration_stamp

__all__ = ["BridgeGraphs"]


class BridgeGraphs:
    def __init__(self, own_namespace: str, graph: str) -> None:
        self.own = "" if own_namespace == "/" else own_namespace
        self.graph = graph
        self.filters: dict[str, GraphFilter] = {}  # namespace ("" the root) -> its graph

    def keep(self, topic: str, data: bytes, t_ns: int | None, now: float) -> bool:
        """Whether to relay ``data`` on ``topic`` (full name; ``t_ns`` its stamp, None if it
        has none): a topic that is not one of a graph's is always relayed."""
        ns, base = names.split_namespace(topic)
        if base is None:
            return True
        graph = configuration_stamp(data, 0)[1] if base == names.CONFIGURATION else ""
        return self.of(ns).keep(base, data, t_ns, now, graph)

    def of(self, ns: str) -> GraphFilter:
        flt = self.filters.get(ns)
        if flt is None:
            flt = self.filters[ns] = GraphFilter(self.graph if ns == self.own else "", None)
        return flt

    def untold(self) -> list[tuple[str, str]]:
        """The refused senders not named yet, each once: ``(full topic, log line)``."""
        out = []
        for ns, flt in self.filters.items():
            for base, sources in flt.sources.items():
                for sender, foreign in sources.untold():
                    line = sources.refusal_line(sender, foreign, "a node of the domain")
                    out.append((ns + base, f"{ns}{line}" if ns else line))
        return out

    @property
    def refused(self) -> int:
        return sum(f.refused for f in self.filters.values())
