"""One graph per loop: whose states and commands a reader takes (pure Python).

Each graph carries an identity, a short token the simulator chooses when it starts (or
that bringup gives every node it runs: ``graph_id``), latched in the simulator's
``/arm/configuration``.  The ``header.frame_id`` of every state the simulator publishes
and of every command its controller answers with is ``<graph>/<instance>``, the instance
a token of the sending process (set once on the reused message: nothing on the tick).

* A reader serves its own graph (with ``ros2 run`` of single nodes and no ``graph_id``,
  the first simulator a controller hears defines its graph) and refuses and counts the
  messages of any other, saying once which node sends them: a stray simulator started by
  mistake on the domain, or a whole second graph, is never answered and never answers.
* Within its graph it serves one sender, the first it hears: a second controller started
  by hand (which takes the first simulator it hears as its graph) is refused and named;
  the first goes on.  When the one served has been silent for ``TAKEOVER_S`` while
  another of the graph sent ``TAKEOVER_MESSAGES``, that one is served (a restarted
  controller).

A message without an identity (``frame_id`` empty: a tool, ``ros2 topic pub``) is taken
as before.
"""

from __future__ import annotations

import secrets

from arm_msgs_py.paramspec import ParamError, ParamSpec

__all__ = [
    "GRAPH_ID",
    "NAME_WAIT_S",
    "SHARED_DEPTH",
    "TAKEOVER_MESSAGES",
    "TAKEOVER_S",
    "GraphSources",
    "check_graph_id",
    "new_graph_id",
]

# the sender served silent this long [s], while another of the graph sent more than this
# many messages: that one is served (a lockstep tick may take seconds on a loaded machine)
TAKEOVER_S = 1.0
TAKEOVER_MESSAGES = 20
# a reader's depth once another sender shares its topic: one DDS history holds every
# writer's samples, so in a reader one deep a 1 kHz stray pushes this graph's out
SHARED_DEPTH = 16
# a refused sender is named once its configuration says which node it is (it is latched,
# and may come after its first messages), or when it has been refused this long [s]
NAME_WAIT_S = 2.0


def new_graph_id() -> str:
    """A fresh identity: ``g`` and 8 hex digits (one in four billion to meet another; the
    letter first, so that no parameter file reads it as a number: ``6381e22`` is one)."""
    return "g" + secrets.token_hex(4)


def check_graph_id(value: str) -> str:
    if len(value) > 32 or not all(c.isascii() and (c.isalnum() or c in "_-") for c in value):
        raise ParamError(
            f"graph_id: {value!r}: at most 32 letters, digits, - or _ (or '' to choose one)"
        )
    return value


GRAPH_ID = ParamSpec(
    "graph_id",
    "string",
    "",
    "the graph this node belongs to (written in the frame_id of its states and commands): "
    "'' = the simulator chooses one at start, a controller takes the first simulator's "
    "it hears; bringup gives every node of a run the same one",
    read_only=True,
)


class GraphSources:
    """The senders on ``topic`` that its reader tells apart (module doc): :meth:`take` for
    each message; :meth:`untold` the senders refused and not named yet."""

    def __init__(self, topic: str, owner: str, graph: str = "") -> None:
        self.topic = topic
        self.owner = owner  # who should send on it (the simulator, the controller)
        self.graph = graph  # "" until the first identified message (adopted)
        self.instance: str | None = None  # the sender served
        self.last_served = 0.0
        self.unserved = 0  # messages of other senders of the graph since the served one's
        self.refused = 0  # messages refused: another graph's, or a second sender's
        self.heard: dict[str, float] = {}  # refused sender (graph/instance) -> last heard [s]
        self.first_heard: dict[str, float] = {}  # refused sender -> first heard [s]
        self.told: set[str] = set()  # refused senders already named in the log

    def take(self, frame_id: str, now: float) -> bool:
        """Whether to take a message whose header names ``frame_id`` (heard at ``now``,
        monotonic [s]); a refused one is counted."""
        if not frame_id:
            return True
        graph, _, instance = frame_id.partition("/")
        if not self.graph:  # the first identity heard defines the graph
            self.graph = graph
        if graph == self.graph:
            if instance == self.instance:
                self.last_served, self.unserved = now, 0
                return True
            others = self.unserved = self.unserved + 1
            if self.instance is None or (
                now - self.last_served > TAKEOVER_S and others > TAKEOVER_MESSAGES
            ):
                self.instance, self.last_served, self.unserved = instance, now, 0
                return True
        self.heard[frame_id] = now
        self.first_heard.setdefault(frame_id, now)
        self.refused += 1
        return False

    def another_graph(self, sender: str) -> bool:
        """Whether ``sender`` (``graph/instance``, as a configuration names it) is of another
        graph than this one (False while this one is not known, or for no identity)."""
        graph = sender.partition("/")[0]
        return bool(graph) and bool(self.graph) and graph != self.graph

    def untold(self, known=None, now: float = 0.0) -> list[tuple[str, bool]]:
        """The refused senders not named yet, each once: ``(graph/instance, foreign)``
        (foreign: another graph's; else a second sender of this graph).  With ``known``
        (a predicate on ``graph/instance``), a sender it does not know yet is held back
        until it has been refused for :data:`NAME_WAIT_S` at ``now`` (monotonic [s])."""
        new = [
            f
            for f in sorted(set(self.heard) - self.told)
            if known is None or known(f) or now - self.first_heard[f] >= NAME_WAIT_S
        ]
        self.told.update(new)
        return [(f, f.partition("/")[0] != self.graph) for f in new]

    def refusal_line(self, sender: str, foreign: bool, who: str) -> str:
        """The log line naming a refused sender (``who``: the node, as far as known)."""
        if foreign:
            return (
                f"{self.topic}: refusing the messages of another graph "
                f"({sender.partition('/')[0]}, from {who}): this node serves graph "
                f"{self.graph}; they are counted, never taken (give each graph its own "
                "namespace or ROS_DOMAIN_ID)"
            )
        return (
            f"{self.topic}: a second {self.owner.removeprefix('the ')} of graph {self.graph} "
            f"({sender}, from {who}): refused, not mixed; the first one ({self.graph}/"
            f"{self.instance}) is served while it sends"
        )
