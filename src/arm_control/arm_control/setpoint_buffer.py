"""Which setpoint a state is answered with: match by time, wait a bounded time, hold.

Pure (no ROS): the controller node and the offline runner use the same class, so
the graph and the offline loop decide alike when a setpoint is late or gone.

* A state at t_k is answered with the setpoint stamped t_k.
* If there is none yet and setpoints are expected, wait (the caller asks again)
  up to ``timeout`` [s, wall time in the node].  Then give up: count it, and do
  not wait again until a setpoint arrives (a lost trajectory must not slow
  every tick by the timeout).
* The first setpoint of a run, when setpoints are *promised* (the controller's
  ``require_setpoint``: bringup started a trajectory for it), is waited for
  however long it takes: a trajectory's first answer waits on discovery and
  first-time work, which a loaded machine can stretch past any timeout, and a
  controller that answered the first states without it would make the run depend
  on the machine's speed.  Past ``timeout`` the lookup says so (``overdue``), once.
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
    overdue: bool = False  # the promised first setpoint is past the timeout (said once)


_WAIT = Lookup(True, None, False, False)


class SetpointBuffer:
    """Setpoints by stamp [ns]; :meth:`lookup` decides for a state (see module doc)."""

    def __init__(self, timeout: float, promised: bool = False) -> None:
        t = float(timeout)
        if not (t >= 0.0 and not math.isnan(t)):
            raise ValueError(f"setpoint_timeout: must be >= 0 [s], got {timeout!r}")
        self.timeout = t
        self.promised = bool(promised)  # the first setpoint is waited for without a timeout
        self.heard = False  # a setpoint has come this run
        self._overdue_said = False
        self.absent = False  # a wait timed out; no waiting until a setpoint comes
        self._by_stamp: dict[int, Reference] = {}

    def __len__(self) -> int:
        return len(self._by_stamp)

    def add(self, stamp_ns: int, ref: Reference) -> bool:
        """Store a setpoint; True if setpoints were absent until now."""
        self._by_stamp[int(stamp_ns)] = ref
        self.heard = True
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
            return Lookup(False, ref, True, False)
        timed_out = False
        if expected and not self.absent and not give_up:
            if waited < self.timeout:
                return _WAIT
            if self.promised and not self.heard:
                said, self._overdue_said = self._overdue_said, True
                return _WAIT if said else Lookup(True, None, False, False, overdue=True)
            timed_out = True
            self.absent = True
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
