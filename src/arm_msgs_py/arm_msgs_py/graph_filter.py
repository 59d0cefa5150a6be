"""Which messages of a graph's topics are this graph's (pure Python): the rule the
recorder (a bag holds one graph) and the Foxglove bridge (a view shows one graph per
namespace) read their topics by.

* States and commands carry the graph's identity (``header.frame_id``,
  :mod:`arm_msgs_py.sources`): another graph's, or a second sender's, are refused.
* ``/clock``, poses, task errors and reports carry none: a stamped message over
  ``FOREIGN_TIME_NS`` from this graph's newest state is another graph's, unless it
  continues its own topic's stream: not before the last message kept there, and within
  ``FOREIGN_TIME_NS`` after it (the inputs are exempt: a user may stamp a goal 0 at any
  time).  That exception is for a reader whose topics are taken at different paces: a
  recorder behind on the states still keeps its own graph's clock and setpoints, which run
  ahead of them, and a recorder behind on the controller's poses and task errors (their
  writer repairing them, processes on a busy machine) still keeps those, which run behind.
* ``/arm/configuration`` names its graph in its text: another graph's is refused.

A refusal is counted (:attr:`GraphFilter.refused`), never an error.
"""

from __future__ import annotations

from arm_msgs_py import names
from arm_msgs_py.cdr import header_frame_id, read_string
from arm_msgs_py.configuration import parse_configuration
from arm_msgs_py.parse import MessageError
from arm_msgs_py.sources import GraphSources

__all__ = ["FOREIGN_TIME_NS", "GraphFilter", "configuration_stamp"]

# a clock, pose or report stamped this far [ns] from this graph's newest state is another's
FOREIGN_TIME_NS = 1_000_000_000
# told apart by their identity, or a user's (a goal may be stamped 0 at any time)
_BY_TIME_EXEMPT = frozenset({names.JOINT_STATES, names.COMMANDS, *names.INPUT_TOPICS})


def configuration_stamp(data: bytes, default: int) -> tuple[int, str]:
    """The sim time of a serialized /arm/configuration message (``default`` if none) and
    the graph it names ("" if none)."""
    try:
        config = parse_configuration(read_string(data, names.CONFIGURATION))
    except MessageError:  # not a configuration: kept, at the time of the last message
        return default, ""
    return config.stamp_ns, config.graph


class GraphFilter:
    """The messages of one graph's topics (named as in the root namespace: ``/joint_states``)
    that are its own: :meth:`keep` for each, in the order they are taken."""

    def __init__(self, graph: str = "", start_ns: int | None = 0) -> None:
        self.sources = {
            names.JOINT_STATES: GraphSources(names.JOINT_STATES, "the simulator", graph),
            names.COMMANDS: GraphSources(names.COMMANDS, "the controller", graph),
        }
        # the newest state of this graph; before the first, ``start_ns``: 0 for a reader that
        # starts with its graph (sim time starts at 0), None for one that joins a running
        # graph (no message is judged by its time before the first state)
        self.graph_ns = start_ns
        self.foreign = 0  # messages refused by their time or their configuration
        self.refused_by_topic: dict[str, int] = {}  # every refusal, by topic
        self._last_kept_ns: dict[str, int] = {}  # the stamp of the last message kept, by topic

    @property
    def graph(self) -> str:
        """The graph's identity ("" until given or heard)."""
        return self.sources[names.JOINT_STATES].graph

    @property
    def refused(self) -> int:
        return self.foreign + sum(s.refused for s in self.sources.values())

    def keep(self, topic: str, data: bytes, t_ns: int | None, now: float, graph: str = "") -> bool:
        """Whether the message ``data`` on ``topic`` is this graph's: ``t_ns`` its stamp
        (None: it has none), ``now`` when it was taken (monotonic [s]), ``graph`` the graph
        a configuration names (:func:`configuration_stamp`)."""
        sources = self.sources.get(topic)
        if sources is not None:
            if not sources.graph:  # one graph for both: the first identity heard on either
                sources.graph = self.graph or self.sources[names.COMMANDS].graph
            if not sources.take(header_frame_id(data), now):
                return self._refuse(topic, by_identity=True)
        if t_ns is not None:
            if self.graph_ns is not None and topic not in _BY_TIME_EXEMPT:
                last = self._last_kept_ns.get(topic)
                if abs(t_ns - self.graph_ns) > FOREIGN_TIME_NS and (
                    last is None or not 0 <= t_ns - last <= FOREIGN_TIME_NS
                ):
                    return self._refuse(topic)  # far from this graph's time: another graph's
                self._last_kept_ns[topic] = t_ns
            if topic == names.JOINT_STATES:
                self.graph_ns = t_ns
        elif topic == names.CONFIGURATION and self.sources[names.JOINT_STATES].another_graph(graph):
            return self._refuse(topic)  # another graph's node
        return True

    def _refuse(self, topic: str, by_identity: bool = False) -> bool:
        if not by_identity:  # (the sources count theirs)
            self.foreign += 1
        self.refused_by_topic[topic] = self.refused_by_topic.get(topic, 0) + 1
        return False

    def refusals(self) -> str:
        """The refusals by topic, for a log line ("" if none): ``/clock 12, /arm/ee_pose 3``."""
        return ", ".join(f"{t} {n}" for t, n in sorted(self.refused_by_topic.items()))
