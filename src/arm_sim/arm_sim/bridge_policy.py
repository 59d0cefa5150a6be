"""What a Foxglove client may do through the bridge: publish on which topics, how fast and
how big, and which parameters it may set.  Pure (no ROS, no sockets): the bridge asks it
and reports its answer to the client.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Iterable

from arm_msgs_py.names import check_namespace

__all__ = ["AssetPolicy", "ClientPolicy", "HoldBack"]

HOLD_S = 5.0  # [s] how long a new channel's messages wait for a ROS subscriber
HOLD_DEPTH = 10  # messages kept per channel meanwhile (the ROS publisher's depth)


class AssetPolicy:
    """The files a client may fetch (Foxglove's ``fetchAsset``: the URDF layer loads the
    meshes the robot's description names): exactly the ``filename`` of every ``<mesh>``
    in a ``/robot_description`` heard (every robot of the graph: each simulator
    publishes its own), by the URI written there; nothing else on the host."""

    def __init__(self) -> None:
        self.allowed: frozenset[str] = frozenset()

    def describe(self, urdf: str) -> int:
        """Take a robot description (one that is not a URDF names nothing); how many
        files it names."""
        import xml.etree.ElementTree as ET

        try:
            root = ET.fromstring(urdf)
        except ET.ParseError:
            return 0
        named = {m.get("filename") for m in root.iter("mesh") if m.get("filename")}
        self.allowed = self.allowed | named  # replaced whole: the SDK's threads read it
        return len(named)

    def refusal(self, uri: str) -> str | None:
        """Why ``uri`` is not served (None: it is)."""
        if uri in self.allowed:
            return None
        if not self.allowed:
            return f"{uri}: no robot description with meshes has been heard"
        return f"{uri}: not a mesh the robot description names"


class HoldBack:
    """A client's messages on a channel just published into ROS, kept until the ROS
    publisher has matched a subscriber (or ``grace`` seconds have passed): a goal
    clicked the moment the channel is advertised is not lost to discovery.  At most
    ``depth`` are kept, the newest."""

    def __init__(self, grace: float = HOLD_S, depth: int = HOLD_DEPTH) -> None:
        self.grace = float(grace)
        self.depth = int(depth)
        self._opened: dict[tuple[int, int], float] = {}
        self._held: dict[tuple[int, int], list[bytes]] = {}

    def opened(self, key: tuple[int, int], now: float) -> None:
        """The ROS publisher of a client channel was made at ``now``."""
        self._opened[key] = now

    def offer(self, key: tuple[int, int], data: bytes, matched: bool, now: float) -> list[bytes]:
        """A message: what to publish now (the held ones first, in order), or [] while
        it waits for a subscriber."""
        held = self._held.setdefault(key, [])
        held.append(data)
        del held[: max(0, len(held) - self.depth)]
        return self.due(key, matched, now)

    def due(self, key: tuple[int, int], matched: bool, now: float) -> list[bytes]:
        """What of ``key``'s held messages to publish now: all once a subscriber matched
        or the grace is over (then nothing is held for it again)."""
        opened = self._opened.get(key)
        if opened is not None and not matched and now - opened < self.grace:
            return []
        self._opened.pop(key, None)
        return self._held.pop(key, [])

    def waiting(self) -> list[tuple[int, int]]:
        """The channels with messages held."""
        return [k for k, v in self._held.items() if v]

    def forget(self, key: tuple[int, int]) -> None:
        self._opened.pop(key, None)
        self._held.pop(key, None)


class ClientPolicy:
    """The allow-lists (capabilities, ``client_topics``, ``writable_parameters``) and the
    limits of client messages: at most ``max_bytes`` each, and per client channel a token
    bucket of ``rate`` a second in bursts of a second's worth (two quick clicks pass, a
    flood does not)."""

    def __init__(
        self,
        capabilities: Iterable[str],
        client_topics: Iterable[str],
        writable: Iterable[str],
        max_bytes: int,
        rate: float,
        namespaces: Iterable[str] = (),
    ) -> None:
        self.namespaces = tuple(namespaces)  # the graphs shown (): every one
        self.caps = set(capabilities)
        self.client_topics = set(client_topics)
        self.writable = list(writable)
        self.max_bytes = int(max_bytes)
        self.rate = float(rate)
        self._tokens: dict[tuple[int, int], tuple[float, float]] = {}

    def shows(self, name: str) -> bool:
        """Whether the topic or node (its full name) ``name`` is in a namespace shown."""
        return not self.namespaces or any(
            ns == "/" or name == ns or name.startswith(ns + "/") for ns in self.namespaces
        )

    def channel_refusal(self, topic: str) -> str | None:
        """Why a client may not publish on ``topic`` (None: it may): one of
        ``client_topics``, in the root namespace or in a namespace shown (``/left/arm/goal``)."""
        if "client_publish" not in self.caps:
            return f"{topic}: refused: this bridge is a read-only viewer (capabilities)"
        if not self.shows(topic) or not any(
            topic == t or (topic.endswith(t) and _namespace(topic[: -len(t)]))
            for t in self.client_topics
        ):
            return (
                f"{topic}: refused: a client may publish only on {sorted(self.client_topics)} "
                "(the bridge's client_topics)"
            )
        return None

    def message_drop(self, key: tuple[int, int], size: int, now: float) -> str | None:
        """What is wrong with a message of ``size`` bytes on client channel ``key`` at
        monotonic time ``now`` [s], to be dropped (None: publish it; its token is spent)."""
        if size > self.max_bytes:
            return f"a client message of {size} bytes (max_client_message_bytes)"
        burst = max(1.0, self.rate)
        tokens, last = self._tokens.get(key, (burst, now))
        tokens = min(burst, tokens + (now - last) * self.rate)
        if tokens < 1.0:
            self._tokens[key] = (tokens, now)
            return "client messages faster than max_client_rate"
        self._tokens[key] = (tokens - 1.0, now)
        return None

    def forget(self, key: tuple[int, int]) -> None:
        """A client channel is gone: its bucket too."""
        self._tokens.pop(key, None)

    def parameter_refusal(self, name: str) -> str | None:
        """Why a client may not set ``<node>.<param>`` ``name`` (None: it may)."""
        # a node in a namespace (left/controller.kp) is the node it is everywhere
        node, _, param = name.partition(".")
        plain = f"{node.rpartition('/')[2]}.{param}"
        if "parameters" in self.caps and any(
            fnmatch.fnmatchcase(name, w) or fnmatch.fnmatchcase(plain, w) for w in self.writable
        ):
            return None
        return f"{name}: read-only here (the bridge's writable_parameters: {self.writable})"


def _namespace(prefix: str) -> bool:
    try:
        return check_namespace(prefix) != "/"
    except ValueError:
        return False
