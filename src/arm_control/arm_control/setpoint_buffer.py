"""Which setpoint a state is answered with: match by time, wait a bounded time, hold.

Pure (no ROS): the controller node and the offline runner use the same class, so
the graph and the offline loop decide alike when a setpoint is late or gone.

* A state at t_k is answered with the setpoint stamped t_k.
* If there is none yet and setpoints are expected, wait (the caller asks again).
  How long is the buffer's *wait* policy (:data:`WAITS`):

  - ``timeout`` (real time): up to ``timeout`` [s, wall time in the node].  Then
    give up: count it, and do not wait again until a setpoint arrives (a lost
    trajectory must not slow every tick by the timeout).
  - ``while_published`` (lockstep, where sim time runs on the answers): as long as
    a setpoint publisher is there (``expected``: the graph, which DDS's liveliness
    keeps), however long that is, said once per wait past ``timeout``; a trajectory
    slowed down by a loaded machine changes no state of the run.  When the
    publisher is gone, give up at once, counted as above.
* Without the exact setpoint, the latest one at or before t_k is held at its
  position, at rest (zero velocity and acceleration): a stale setpoint never
  drives the arm along a trajectory that is no longer there.  With none at all
  the tasks hold their own values.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from arm_msgs_py.reference import Reference

__all__ = ["Lookup", "SetpointBuffer"]


class Lookup(NamedTuple):
    wait: bool  # ask again later (nothing to answer with yet)
    reference: Reference | None  # the setpoint to use; None: the tasks hold their own
    exact: bool  # the setpoint stamped with the state's time
    timed_out: bool  # this lookup gave up waiting (setpoints are now taken as absent)
    overdue: bool = False  # a wait while published is past the timeout (said once a wait)


WAITS = ("timeout", "while_published")  # the wait policies (module doc)


_WAIT = Lookup(True, None, False, False)


class SetpointBuffer:
    """Setpoints by stamp [ns]; :meth:`lookup` decides for a state (see module doc)."""

    def __init__(self, timeout: float, wait: str = "timeout") -> None:
        t = float(timeout)
        if not (t >= 0.0 and not math.isnan(t)):
            raise ValueError(f"setpoint_timeout: must be >= 0 [s], got {timeout!r}")
        if wait not in WAITS:
            raise ValueError(f"setpoint_wait: {wait!r} is not one of {list(WAITS)}")
        self.timeout = t
        self.wait = wait
        self.absent = False  # a wait gave up; no waiting until a setpoint comes
        self._overdue_said = False  # this wait's overdue was said
        self._published = False  # while_published: a publisher was there (since a give-up)
        self._by_stamp: dict[int, Reference] = {}

    def __len__(self) -> int:
        return len(self._by_stamp)

    def add(self, stamp_ns: int, ref: Reference) -> bool:
        """Store a setpoint; True if setpoints were absent until now."""
        self._by_stamp[int(stamp_ns)] = ref
        back, self.absent = self.absent, False
        return back

    def lookup(
        self, stamp_ns: int, waited: float, expected: bool = True, give_up: bool = False
    ) -> Lookup:
        """The setpoint for a state stamped ``stamp_ns`` that has waited ``waited`` [s].

        ``expected``: a setpoint publisher exists (otherwise never wait);
        ``give_up``: answer now whatever is there (a newer state is waiting).
        """
        ref = self._by_stamp.get(stamp_ns)
        if ref is not None:
            self._forget_before(stamp_ns)
            self._overdue_said = False
            return Lookup(False, ref, True, False)
        timed_out = False
        if self.wait == "while_published":
            self._published = self._published or expected
            if expected and not give_up:
                if waited < self.timeout or self._overdue_said:
                    return _WAIT
                self._overdue_said = True
                return Lookup(True, None, False, False, overdue=True)
            if not expected and self._published and not self.absent:
                timed_out = self.absent = True  # the publisher is gone: given up
                self._published = False
        elif expected and not self.absent and not give_up:
            if waited < self.timeout:
                return _WAIT
            timed_out = True
            self.absent = True
        self._overdue_said = False
        older = [k for k in self._by_stamp if k <= stamp_ns]
        if not older:
            return Lookup(False, None, False, timed_out)
        used = max(older)
        self._forget_before(used)  # keep the one used, for holding
        return Lookup(False, self._by_stamp[used].stopped(), False, timed_out)

    def _forget_before(self, stamp_ns: int) -> None:
        """Drop the setpoints stamped before ``stamp_ns``.  They come in stamp order, so
        the oldest are first in the dict: stop at the first one to keep (an out-of-order
        one left behind goes with a full sweep once the buffer has grown)."""
        by = self._by_stamp
        if len(by) > 1000:
            for k in [k for k in by if k < stamp_ns]:
                del by[k]
            return
        for k in list(by):
            if k >= stamp_ns:
                break
            del by[k]
