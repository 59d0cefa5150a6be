"""What a Foxglove client may do through the bridge: publish on which topics, how fast and
how big, and which parameters it may set.  Pure (no ROS, no sockets): the bridge asks it
and reports its answer to the client.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Iterable

__all__ = ["ClientPolicy"]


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
    ) -> None:
        self.caps = set(capabilities)
        self.client_topics = set(client_topics)
        self.writable = list(writable)
        self.max_bytes = int(max_bytes)
        self.rate = float(rate)
        self._tokens: dict[tuple[int, int], tuple[float, float]] = {}

    def channel_refusal(self, topic: str) -> str | None:
        """Why a client may not publish on ``topic`` (None: it may)."""
        if "client_publish" not in self.caps:
            return f"{topic}: refused: this bridge is a read-only viewer (capabilities)"
        if topic not in self.client_topics:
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
        if "parameters" in self.caps and any(fnmatch.fnmatchcase(name, w) for w in self.writable):
            return None
        return f"{name}: read-only here (the bridge's writable_parameters: {self.writable})"
