"""When a recording may let the run start: a pure rule (no ROS import).

A lockstep simulator starts when every subscriber it waits for is on ``/joint_states``,
the recorder among them.  A writer offers a late reader only its history (1 s of a
control topic, :data:`arm_msgs_py.qos.CONTROL_WRITER`), and on a busy machine the
recorder may discover the controller's writers seconds after the simulator started: the
bag would lack the run's first commands.  So a recorder told which topics must be
recorded from their first message (``wait_for_publishers``; bringup names the control
topics of the nodes it starts, :data:`arm_msgs_py.names.LOOP_TOPICS`) subscribes to
``/joint_states`` only once each of them has a matched publisher (it polls its readers'
matched counts until then): the start then waits
for the recording, whatever the machine's speed.
"""

from __future__ import annotations

from collections.abc import Iterable

from arm_msgs_py import names

__all__ = ["RecordingStart"]


class RecordingStart:
    """The topics still without a matched publisher; :meth:`matched` says when the last
    one got one (once): the moment to subscribe to ``/joint_states``."""

    def __init__(self, wait_for: Iterable[str]) -> None:
        self.waiting = set(wait_for) - {names.JOINT_STATES}
        self.open = not self.waiting  # nothing to wait for: /joint_states at once

    def matched(self, topic: str, publishers: int) -> bool:
        """``topic``'s reader now has ``publishers`` matched writers; True exactly once,
        when the last topic waited for has one."""
        if self.open or publishers <= 0 or topic not in self.waiting:
            return False
        self.waiting.discard(topic)
        self.open = not self.waiting
        return self.open

    def describe(self) -> str:
        """What is still missing, for the log."""
        return ", ".join(sorted(self.waiting)) or "nothing"
