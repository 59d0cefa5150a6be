"""The states a recording misses: gaps in the stamps of ``/joint_states`` (no ROS import).

The simulator publishes one state a tick, stamped on the control period's grid, so the
states a bag should hold from its first to its last are known from the stamps alone:
``(last - first) / period + 1``.  A recorder that falls behind by more than what the
writers keep for it (:data:`arm_msgs_py.qos.CONTROL_WRITER`: 5 s at 1 kHz) misses
states; so does a simulator whose publishing batches were dropped (counted on its
``/diagnostics``).
:class:`StampGaps` counts them with O(1) work a message, the period being the smallest
step seen between two consecutive states.
"""

from __future__ import annotations

__all__ = ["StampGaps"]


class StampGaps:
    """Feed :meth:`add` each kept state's stamp [ns], in arrival order; :attr:`missing`
    is how many states of the grid between the first and the newest are not there."""

    def __init__(self) -> None:
        self.count = 0  # distinct stamps taken
        self.first: int | None = None
        self.last: int | None = None
        self.step = 0  # the smallest positive step between consecutive states [ns]
        self.behind = 0  # stamps older than the newest (a reordered delivery)

    def add(self, stamp_ns: int) -> None:
        last = self.last
        if last is None:
            self.first = self.last = stamp_ns
            self.count = 1
            return
        step = stamp_ns - last
        if step > 0:
            self.last = stamp_ns
            self.count += 1
            if self.step == 0 or step < self.step:
                self.step = step
        elif step < 0:
            self.behind += 1  # counted once it is known to fill a gap

    @property
    def expected(self) -> int:
        """States on the grid from the first to the newest (0 before the second)."""
        if self.first is None or self.last is None or self.step == 0:
            return self.count
        return int(round((self.last - self.first) / self.step)) + 1

    @property
    def missing(self) -> int:
        return max(0, self.expected - self.count - self.behind)
