"""One graph per domain: a topic that must have one publisher, watched (pure Python).

``/joint_states`` has one publisher, the simulator; ``/arm/joint_commands`` one, the
controller.  A second one (a second graph started by mistake on the same
``ROS_DOMAIN_ID``, a stray node, a tool) would interleave its messages with the
first's, and nothing in a JointState says which graph it came from (rclpy gives no
publisher id per message).  So while a topic has more than one publisher its reader
refuses every message on it, with this reason, and says so once in the log and on
/diagnostics; when one publisher is left it takes them again.
"""

from __future__ import annotations

import os

__all__ = ["SinglePublisher"]


class SinglePublisher:
    """The publisher count of ``topic`` (see the module doc); :meth:`update` with each new
    count returns the line to log when the state changes (None otherwise)."""

    def __init__(self, topic: str, owner: str) -> None:
        self.topic = topic
        self.owner = owner  # who should be its only publisher
        self.publishers = 0
        self.mixed = False

    @property
    def reason(self) -> str:
        domain = os.environ.get("ROS_DOMAIN_ID", "0")
        return (
            f"{self.topic} has {self.publishers} publishers, it should have one ({self.owner}): "
            f"a second graph on ROS_DOMAIN_ID {domain}? Its messages are refused, not mixed, "
            "until one publisher is left (give each graph its own ROS_DOMAIN_ID)"
        )

    def update(self, publishers: int) -> str | None:
        self.publishers = int(publishers)
        mixed = self.publishers > 1
        if mixed == self.mixed:
            return None
        self.mixed = mixed
        if mixed:
            return self.reason
        return f"{self.topic} has one publisher again: its messages are taken again"
