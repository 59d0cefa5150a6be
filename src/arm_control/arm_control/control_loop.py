"""The controller's state/setpoint handshake, pure (no ROS).

:class:`ControlLoop` is what the controller node does with the states and
setpoints it hears, and what the offline runner drives through its in-memory
transport:

* A state (t_k) is checked: its stamp must be after the last state's and not
  from the future: more than ``FUTURE_TOLERANCE_NS`` past both the clock and the
  last state (a controller that was stalled, or whose /clock lags, still answers
  the states that follow the last one it answered; a lockstep simulator publishes
  no /clock while it waits, so a stale clock alone must never stop it).  It becomes
  the *pending* state; a newer state replaces a pending one, which is then
  answered at once with what is there (a controller that falls behind answers
  the newest state, not a backlog).  The last state again (the simulator sent it
  again: a sample lost on the way) is answered again with the same torque, or, still
  waiting, with nothing yet.
* The pending state is answered with the setpoint stamped t_k
  (:class:`~arm_control.setpoint_buffer.SetpointBuffer`): if it is not there and
  setpoints are expected, the state waits (a setpoint of its stamp, or
  :meth:`ControlLoop.watch`, resumes it) up to the buffer's timeout, then the
  latest setpoint is held at rest; with the buffer's ``while_published`` wait, as
  long as a setpoint publisher is there (lockstep).  With the ``timeout`` wait, the
  time waited runs from the first state since the last one answered with its own
  setpoint: states that come faster than the timeout, each answering the one before
  with what is there, do not wait out a new timeout each (every state a period late,
  for a trajectory that fell behind or stopped, forever).
* The answer is :meth:`Controller.update`'s torque (always finite), handed to
  :meth:`LoopOutputs.command`; the loop counts ticks, fallbacks, torque-limited
  ticks and barrier ticks for the diagnostics.
* No state for ``state_timeout``: the simulator is *lost* (reported once, and
  again when states come back), unless its last state was at the time it said it
  holds at (:meth:`ControlLoop.simulator_stops_at`, its ``stop_time``): then it is
  *holding*, said once at INFO (a run that ended as planned is no fault).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from arm_control.controller import Controller, ControlOutput
from arm_control.setpoint_buffer import SetpointBuffer
from arm_msgs_py import diagnostics as diag
from arm_msgs_py.reference import Reference

__all__ = ["FUTURE_TOLERANCE_NS", "ControlLoop", "LoopOutputs"]

# a state may arrive before the /clock message of its own time: by this much at most [ns]
FUTURE_TOLERANCE_NS = 1_000_000_000


class LoopOutputs(Protocol):
    def command(self, stamp_ns: int, out: ControlOutput, tick: int) -> None:
        """Publish the torque answering the state stamped ``stamp_ns`` (the ``tick``-th
        answer; ``out.result`` has the task rows, None for the fallback torque)."""

    def resend(self, stamp_ns: int, tau: np.ndarray) -> None:
        """Publish the torque that answered the state stamped ``stamp_ns`` again (the
        simulator sent that state again)."""

    def log(self, level: str, message: str, every_tick: bool = False) -> None:
        """``level``: ``info``, ``warning`` or ``error``; ``every_tick``: a message that
        may come on every tick (to be throttled)."""


class ControlLoop:
    """The handshake around one :class:`Controller` (see the module doc).

    ``expected()``: whether setpoints are expected now (a setpoint publisher
    exists, or they are required); ``clock()``: wall time [s], for the waits.
    """

    def __init__(
        self,
        controller: Controller,
        setpoints: SetpointBuffer,
        out: LoopOutputs,
        *,
        state_timeout: float,  # the controller table's (arm_control.controller_params)
        expected: Callable[[], bool] = lambda: True,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.controller = controller
        self.setpoints = setpoints
        self.out = out
        self.state_timeout = float(state_timeout)
        self.expected = expected
        self.clock = clock
        self.pending: tuple[int, float, np.ndarray, np.ndarray, float] | None = None
        self.last_state_ns = -1
        self.last_state_wall: float | None = None
        self.simulator_lost = False
        self.stop_ns: int | None = None  # the simulator holds at this sim time [ns]
        self._step_ns = 0  # the last step between two states [ns]
        self.counts = {
            diag.TICKS: 0,
            diag.REJECTED_STATES: 0,
            diag.FOREIGN_STATES: 0,
            diag.REJECTED_SETPOINTS: 0,
            diag.SETPOINT_WAITS_TIMED_OUT: 0,
            diag.STACK_FALLBACKS: 0,
            diag.TORQUE_LIMITED: 0,
            diag.BARRIER_TICKS: 0,
            diag.BARRIER_ROWS_MAX: 0,
        }
        self._answer: tuple[int, np.ndarray] | None = None  # the last state's stamp, torque
        self.levels_cut: list[str] = []  # the levels the torque limits cut last, with scales
        self.disturbance: np.ndarray | None = None
        # the wall time the first state came since the last answered with its own setpoint
        self._missing_since: float | None = None
        self._missing_said = False  # its timeout was counted and said

    # ------------------------------------------------------------------ inputs
    def state(self, stamp_ns: int, q, qd, clock_ns: int | None = None) -> str | None:
        """A parsed state stamped ``stamp_ns`` (``clock_ns``: the sim time now, None when
        no clock is known).  Returns the reason if it is rejected (counted), else None."""
        t = stamp_ns / 1e9
        if stamp_ns == self.last_state_ns:
            # the simulator sent it again (a state or the answer lost on the way): the
            # same answer again, or, still waiting for its setpoint, nothing yet; the
            # simulator is there all the same
            self._heard()
            if self.pending is None and self._answer is not None and self._answer[0] == stamp_ns:
                self.out.resend(stamp_ns, self._answer[1])
            return None
        if stamp_ns < self.last_state_ns:
            return self.reject(diag.REJECTED_STATES, f"stamp {t:.9f} s is not after the last state")
        if (
            clock_ns is not None
            and stamp_ns > max(clock_ns, self.last_state_ns) + FUTURE_TOLERANCE_NS
        ):
            return self.reject(
                diag.REJECTED_STATES,
                f"stamp {t:.9f} s is from the future (clock at {clock_ns / 1e9:.9f} s)",
            )
        if self.last_state_ns >= 0:
            self._step_ns = stamp_ns - self.last_state_ns
        self.last_state_ns = stamp_ns
        now = self._heard()
        if self.pending is not None:  # a newer state replaces one still waiting
            self._process(give_up=True)
        self.pending = (stamp_ns, t, q, qd, now)
        self._process()
        return None

    def simulator_stops_at(self, stop_time: float) -> None:
        """The simulator holds once its sim time reaches ``stop_time`` [s] (0: never), as its
        configuration or its own parameters say."""
        self.stop_ns = int(round(stop_time * 1e9)) if stop_time > 0.0 else None

    @property
    def simulator_holding(self) -> bool:
        """The last state was the one the simulator holds at (its stop time)."""
        stop = self.stop_ns
        return stop is not None and self.last_state_ns + self._step_ns // 2 >= stop

    def _heard(self) -> float:
        """A state came (new, or the last one again): the simulator is there."""
        now = self.last_state_wall = self.clock()
        if self.simulator_lost:
            self.simulator_lost = False
            self.out.log("info", "states are back: commanding again")
        return now

    def setpoint(self, stamp_ns: int, ref: Reference) -> None:
        """A parsed setpoint for the state stamped ``stamp_ns``."""
        if self.setpoints.add(stamp_ns, ref):
            self.out.log("info", "setpoints are back")
        if self.pending is not None and self.pending[0] == stamp_ns:
            self._process()

    def reject(self, counter: str, reason: str) -> str:
        """Count a rejected input under ``counter``; returns the reason."""
        self.counts[counter] += 1
        return reason

    def watch(self) -> None:
        """The wall-clock watch: a waiting state whose time is up, the state timeout."""
        if self.pending is not None:
            self._process()
        if (
            self.last_state_wall is not None
            and not self.simulator_lost
            and self.clock() - self.last_state_wall > self.state_timeout
        ):
            self.simulator_lost = True
            if self.simulator_holding:
                self.out.log(
                    "info",
                    f"simulator holding at stop_time {self.stop_ns / 1e9:g} s (its last state "
                    "answered): nothing to command until it steps on",
                )
                return
            self.out.log(
                "error",
                f"no state for {self.state_timeout:g} s: simulator lost, not commanding until it is back",
            )

    # ------------------------------------------------------------------ control
    def _process(self, give_up: bool = False) -> None:
        stamp_ns, t, q, qd, arrived = self.pending
        since = arrived
        if self._missing_since is not None and self.setpoints.wait == "timeout":
            since = self._missing_since  # module doc: one timeout for a run of them
        found = self.setpoints.lookup(
            stamp_ns, self.clock() - since, expected=self.expected(), give_up=give_up
        )
        if found.wait:
            if found.overdue:
                self.out.log(
                    "warning",
                    f"no setpoint yet for t = {t:.6f} s after {self.setpoints.timeout:g} s: "
                    "waiting for it while the trajectory is there (setpoint_wait "
                    "while_published)",
                )
            return  # the watch or the setpoint itself resumes
        if found.timed_out and not self._missing_said:
            # (once a run of states without their own: a trajectory behind them sends
            # setpoints that end each give-up, and each would say it again)
            self._missing_said = True
            self.counts[diag.SETPOINT_WAITS_TIMED_OUT] += 1
            why = (
                "the setpoint publisher is gone"
                if self.setpoints.wait == "while_published"
                else f"none within {self.setpoints.timeout:g} s"
            )
            self.out.log(
                "warning",
                f"no setpoint for t = {t:.6f} s ({why}): holding the last one at rest (or the "
                "measured pose) until setpoints come again",
            )
        self.pending = None
        if found.exact:
            self._missing_since = None
            self._missing_said = False
        elif self._missing_since is None:
            self._missing_since = arrived
        out = self.controller.update(t, q, qd, found.reference)  # finite: see update
        counts = self.counts
        tick = counts[diag.TICKS]
        self.out.command(stamp_ns, out, tick)  # the command first: the simulator waits for it
        self._answer = (stamp_ns, out.tau)
        counts[diag.TICKS] = tick + 1
        scales = out.level_scales
        # the lowest level gives way first: any level cut means the last one is
        if scales is not None and scales[-1] < 1.0:
            counts[diag.TORQUE_LIMITED] += 1
            names_ = self.controller.stack.names
            self.levels_cut = [
                f"{names_[k]}:{scales[k]:.3f}" for k in range(len(names_)) if scales[k] < 1.0
            ]
        if out.fallback is not None:
            counts[diag.STACK_FALLBACKS] += 1
            self.out.log(
                "warning",
                f"t = {t:.6f} s: the stack cannot be evaluated ({out.fallback}): "
                "commanded the fallback torque g(q) - D qd",
                every_tick=True,
            )
            return
        self.disturbance = out.disturbance
        if self.controller.stack.has_barriers:
            active = out.result.active_barrier_rows
            if active > 0:
                counts[diag.BARRIER_TICKS] += 1
                counts[diag.BARRIER_ROWS_MAX] = max(counts[diag.BARRIER_ROWS_MAX], active)
