"""The controller inside the simulator's loop, pure (no ROS): read -> update -> write.

ros2_control's controller manager loads the controllers into its own process and
calls ``read()``, every controller's ``update()`` and ``write()`` in one loop on
one thread: the command path never leaves it.  :class:`ComposedLoop` does the
same for the simulator's :class:`~arm_sim.stepping.SteppingCore` and the
controller's :class:`~arm_control.control_loop.ControlLoop`: the state the core
publishes goes straight to the loop, and the loop's answer straight back to the
core, in the same tick, with no message in between.

* **Lockstep.**  The state for t_k goes to the controller, its command steps the
  arm, the state for t_k+1 goes to the controller, ... until a state has to wait
  for its setpoint (the trajectory's message: the only input from outside); the
  setpoint's arrival (:meth:`ComposedLoop.setpoint`) goes on from there.  The
  same protocol as the process graph and the offline loop, so the same states.
* **Real time.**  Each period (:meth:`ComposedLoop.tick`) the arm steps with the
  command of the state before, and the new state is answered before the tick
  ends: every state gets its own command unless its setpoint is missing.

The core's and the loop's outputs still go to their nodes (for the topics and the
recorder); the node adapters call :meth:`state` and :meth:`command` from them.
Nothing is ever called recursively: the hand-over is a loop (:meth:`pump`) that
runs until neither side has anything for the other.

Threads: every entry point takes the core's lock, the one lock of the loop, so a
setpoint or a parameter change from the executor thread and a tick from the
stepping thread never overlap (:meth:`locked` for the node's own changes).
"""

from __future__ import annotations

import numpy as np

from arm_control.control_loop import ControlLoop
from arm_sim.stepping import SteppingCore

__all__ = ["ComposedLoop"]


class ComposedLoop:
    """One :class:`SteppingCore` and one :class:`ControlLoop` in one loop (module doc)."""

    def __init__(self, core: SteppingCore, loop: ControlLoop) -> None:
        self.core = core
        self.loop = loop
        self.lock = core.lock
        self._state: tuple[int, np.ndarray, np.ndarray] | None = None
        self._answer: tuple[int, np.ndarray] | None = None
        # what one side refused of the other's (never, unless the protocol is broken)
        self.refused = 0
        self.last_refusal = ""

    # ------------------------------------------------------- from the adapters
    def state(self, stamp_ns: int, q, qd) -> None:
        """The core published the state stamped ``stamp_ns`` (copied: the physics goes on)."""
        self._state = (stamp_ns, np.array(q, dtype=float), np.array(qd, dtype=float))

    def command(self, stamp_ns: int, tau) -> None:
        """The loop answered the state stamped ``stamp_ns`` with ``tau`` (new each tick)."""
        self._answer = (stamp_ns, tau)

    # ------------------------------------------------------------ entry points
    def tick(self) -> None:
        """One real-time period: step with the held command, answer the new state."""
        with self.lock:
            self.core.realtime_tick()
            self.pump()

    def watch(self, ready: bool) -> None:
        """The simulator's wall-clock watch (the start, the command timeout)."""
        with self.lock:
            self.core.watch(ready)
            self.pump()

    def setpoint(self, stamp_ns: int, ref) -> None:
        """A setpoint from the trajectory: a state waiting for it is answered now."""
        with self.lock:
            self.loop.setpoint(stamp_ns, ref)
            self.pump()

    def loop_watch(self) -> None:
        """The controller's wall-clock watch (a setpoint wait that timed out)."""
        with self.lock:
            self.loop.watch()
            self.pump()

    def locked(self):
        """The loop's lock, for a change that must not meet a tick halfway (a parameter)."""
        return self.lock

    # ------------------------------------------------------------------ internals
    def _refused(self, reason: str) -> None:
        self.refused += 1
        self.last_refusal = reason

    def pump(self) -> None:
        """Hand each side what the other gave it until neither has anything left: the
        state to the loop, the answer to the core (which, in lockstep, steps at once and
        publishes the next state)."""
        with self.lock:
            while True:
                if self._state is not None:
                    (stamp_ns, q, qd), self._state = self._state, None
                    reason = self.loop.state(stamp_ns, q, qd, clock_ns=stamp_ns)
                    if reason is not None:
                        self._refused(f"state: {reason}")
                elif self._answer is not None:
                    (stamp_ns, tau), self._answer = self._answer, None
                    reason = self.core.command(stamp_ns, tau)
                    if reason is not None:
                        self._refused(f"command: {reason}")
                else:
                    return
