"""The simulator's stepping protocol, pure (no ROS): start, lockstep, fault, resume.

:class:`SteppingCore` owns the physics and decides, for every event, whether the
arm steps and with which torque.  The simulator node and the offline runner
drive the same core, so the graph and the offline loop step alike by
construction; the node only turns messages into calls and the core's outputs
(:class:`StepOutputs`) into messages.

The protocol:

* **Start.**  :meth:`SteppingCore.watch` is told whether the graph is ready (the
  subscribers there); ready for ``start_delay`` seconds, it publishes the state
  for t_0.  The arm holds there (as a robot's brakes hold it until a controller
  is active) until the first command: in real time the stepping on the wall
  clock starts with it, so the first period is stepped with a controller's
  torque, never with none (and a controller whose first setpoint is a few
  periods away does not meet an arm already falling).  Until that command, in
  real time, the initial state goes out again every ``state_repeat`` seconds: a
  controller whose reader matched after the first state would otherwise never
  hear one.  No command within ``command_timeout``: in real time the fault below,
  which steps; in lockstep the start waits for the first one however long it takes.
* **Lockstep.**  The state for t_k is out; the command stamped t_k steps the arm
  one control period with that torque, and the state for t_k+1 goes out.
* **Real time.**  From the first command on, :meth:`SteppingCore.realtime_tick`
  (every period of the wall clock) steps with the latest command held.
* **Fault.**  In real time, no command for ``command_timeout`` of wall time; in
  lockstep, where sim time runs on the answers, no controller any more (its command
  publisher gone from the graph: DDS's liveliness says when a process died or
  stopped), never a wait alone: a loaded machine slows a lockstep run but changes
  none of its states (a wait past ``command_timeout`` is said, once, and the
  waiting state goes out again every ``command_timeout``, with ``state_repeat``:
  a state or an answer lost on the way does not stall the run).  The fault
  applies the safe torque ``g(q) - D qd`` (:func:`arm_sim.model.safe_torque`),
  stepping in real time, until a command answers a state from the fault on (an
  answer to an older one is a dead controller's, still queued: *stale*).  In
  lockstep that command steps at once and lockstep resumes.
* **Rejected** commands (ahead of the state, older than the last command) are
  counted with their reason and change nothing; an answer to an older state in
  lockstep (after a fault) is *stale*: counted, not applied.
* **Hold.**  In lockstep, the state of the first tick at or after a time of
  ``hold_at`` is not published until that time is taken out of ``hold_at``
  (:meth:`SteppingCore.set`): bringup makes its timed parameter changes there, so a
  change lands on that tick in every run, as offline.  No command is due meanwhile.
* **Stop.**  At ``stop_time`` the arm holds: no more steps.

Threads: in real time the stepping thread calls :meth:`realtime_tick` while the
executor thread calls :meth:`command` and :meth:`watch`.  Every entry point
takes :attr:`SteppingCore.lock`, the one hand-off between them: the core's state
(physics, fault, latest torque, counters) is only read or changed under it.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Protocol

import numpy as np

from arm_sim.model import safe_torque
from arm_sim.physics import ArmPhysics
from arm_sim.stepping_stats import SteppingStats

__all__ = ["PROTOCOL_PARAMS", "TIME_EPS", "StepOutputs", "SteppingCore", "SteppingStats"]

# the simulator parameters the core takes (each may change while it runs)
PROTOCOL_PARAMS = (
    "command_timeout",
    "start_delay",
    "stop_time",
    "safe_damping",
    "hold_at",
    "clock_every",
)

TIME_EPS = 1e-9  # [s] a time "at or after" another, to the rounding of sim time
SENT_KEPT = 1000  # published states whose send time is kept, for the latency


class StepOutputs(Protocol):
    """What the core asks of its transport (the node, or the offline bus)."""

    def state(self, stamp_ns: int, ticks: int) -> None:
        """Publish the physics' current state, stamped ``stamp_ns`` (after ``ticks`` steps)."""

    def stepping(self, on: bool) -> None:
        """Start (or stop) calling :meth:`SteppingCore.realtime_tick` every period.  A
        tick that still comes after ``False`` does nothing: the core checks."""

    def log(self, level: str, message: str) -> None:
        """``level``: ``info``, ``warning`` or ``error``."""


class SteppingCore:
    """The simulator's protocol around one :class:`ArmPhysics` (see the module doc).

    The :data:`PROTOCOL_PARAMS` are the simulator table's (:data:`~arm_sim.simulator_params.SIMULATOR`),
    required here, never defaulted a second time; ``state_repeat`` is the node's.
    """

    def __init__(
        self,
        physics: ArmPhysics,
        out: StepOutputs,
        *,
        lockstep: bool,
        command_timeout: float,
        start_delay: float,
        stop_time: float,
        safe_damping: float,
        hold_at,
        clock_every: int,
        state_repeat: float = 0.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.physics = physics
        self.out = out
        self.lockstep = lockstep
        self.command_timeout = float(command_timeout)
        self.start_delay = float(start_delay)
        self.stop_time = float(stop_time)
        self.safe_damping = float(safe_damping)
        self.hold_at = tuple(sorted(float(t) for t in hold_at))
        self.clock_every = int(clock_every)  # a state with /clock: every this many ticks
        self.holding = False  # a state is held back (hold_at)
        # real time, before the first command: the initial state again this often [s] (0: never)
        self.state_repeat = float(state_repeat)
        self._repeated = 0.0
        self._wait_said = False  # lockstep: this wait for a command was said
        self.clock = clock
        self.lock = threading.RLock()
        self.stats = SteppingStats()
        self.started = False
        self.stepping_on = False  # stepping on the wall clock (real time, or a fault)
        self.stopped = False
        self.fault = False
        self.fault_ns = 0  # the state current when the fault began
        self.start_wall: float | None = None
        self.stop_wall: float | None = None
        self._ready_since: float | None = None
        self.latest_tau = np.zeros(physics.arm.n)
        self.last_command_ns = -1
        self.last_command_wall = clock()
        self._sent: dict[int, float] = {}  # state stamp [ns] -> wall time it was published
        self._sent_order: deque[int] = deque()

    # ------------------------------------------------------------------ state
    @property
    def stamp_ns(self) -> int:
        """The current state's stamp [ns]."""
        return int(round(self.physics.t * 1e9))

    @property
    def awaiting_first_command(self) -> bool:
        return self.started and self.stats.ticks == 0 and self.last_command_ns < 0

    def set(self, **changes) -> None:
        """Change the protocol's settings (``command_timeout``, ``start_delay``,
        ``stop_time``, ``safe_damping``, ``hold_at``) while it runs; a held state whose
        time left ``hold_at`` goes out now."""
        with self.lock:
            for name, value in changes.items():
                if name not in PROTOCOL_PARAMS:
                    raise KeyError(name)
                if name == "hold_at":
                    self.hold_at = tuple(sorted(float(t) for t in value))
                elif name == "clock_every":
                    self.clock_every = int(value)
                else:
                    setattr(self, name, float(value))
            if self.holding and not self._held_here():
                self.holding = False
                self.last_command_wall = self.clock()  # the command is due from now
                self._publish()

    def clock_due(self, ticks: int) -> bool:
        """Whether the state after ``ticks`` steps goes out with /clock."""
        return ticks % self.clock_every == 0

    def _held_here(self) -> bool:
        """A time of ``hold_at`` at or before the current state's (lockstep only)."""
        t = self.physics.t + TIME_EPS
        return self.lockstep and any(0.0 < h <= t for h in self.hold_at)

    # ------------------------------------------------------------------ events
    def watch(self, ready: bool = True, controller: bool = True) -> None:
        """The wall-clock watch (every few ms): the start once ``ready`` has held for
        ``start_delay``; the fault: in real time no command for ``command_timeout``, in
        lockstep no ``controller`` (a command publisher: gone from the graph)."""
        with self.lock:
            if self.stopped:
                return
            now = self.clock()
            if not self.started:
                if not ready:
                    self._ready_since = None
                    return
                if self._ready_since is None:
                    self._ready_since = now
                if now - self._ready_since >= self.start_delay:
                    self.started = True
                    self.start_wall = self.last_command_wall = self._repeated = now
                    self._publish()  # real time: the stepping starts with the first command
                return
            if (
                self.state_repeat > 0.0
                and not self.lockstep
                and self.awaiting_first_command
                and not self.fault
                and now - self._repeated >= self.state_repeat
            ):
                self._repeated = now
                self.out.state(self.stamp_ns, 0)  # the same state again (not counted twice)
            if self.holding or self.fault:
                return  # nothing is due while a state is held back
            silent = now - self.last_command_wall > self.command_timeout
            if not self.lockstep:
                if silent:
                    self._declare_fault(f"no command for {self.command_timeout:g} s")
                return
            # lockstep: sim time runs on the answers, so the core waits for one as long as
            # the controller is there (a loaded machine slows it; it changes no state)
            if not controller and not self.awaiting_first_command:
                self._declare_fault("the controller is gone (no command publisher)")
            elif silent:
                if not self._wait_said:
                    self._wait_said = True
                    first = "first " if self.awaiting_first_command else ""
                    self.out.log(
                        "warning",
                        f"no command for {self.command_timeout:g} s at t = "
                        f"{self.physics.t:.3f} s: lockstep waits for the controller's {first}"
                        "answer while it is there (and sends its state again)",
                    )
                if self.state_repeat > 0.0 and now - self._repeated >= self.command_timeout:
                    # a state or its answer can be lost (a reader that matched again after
                    # a stop): the same state again, which the controller answers again
                    self._repeated = now
                    self.out.state(self.stamp_ns, self.stats.ticks)

    def _declare_fault(self, why: str) -> None:
        self.fault = True
        self.fault_ns = self.stamp_ns  # only an answer to this state or a later one ends it
        self.stats.faults += 1
        self.out.log(
            "error",
            f"{why} at t = {self.physics.t:.3f} s: applying the safe torque "
            "(gravity compensation + damping)",
        )
        if not self.stepping_on:
            self._stepping(True)

    def command(self, stamp_ns: int, tau: np.ndarray) -> str | None:
        """A parsed command (finite, one torque per joint) answering the state stamped
        ``stamp_ns``.  Returns the reason if it is rejected (counted), else None."""
        with self.lock:
            now_ns = self.stamp_ns
            if stamp_ns > now_ns:
                self.stats.rejected += 1
                return f"stamp {stamp_ns} ns is ahead of the state ({now_ns} ns)"
            if stamp_ns < self.last_command_ns:
                self.stats.rejected += 1
                return f"stamp {stamp_ns} ns is older than the last command's"
            now = self.clock()
            sent = self._sent.pop(stamp_ns, None)
            if sent is not None:
                self.stats.latencies.append(now - sent)
                if stamp_ns == now_ns:
                    self.stats.answered += 1
            if self.fault and stamp_ns < self.fault_ns:
                self.stats.stale += 1  # a dead controller's answer, still queued
                return None
            if self.lockstep and not self.fault and self.started and stamp_ns != now_ns:
                self.stats.stale += 1  # an answer to an older state (after a fault)
                return None
            self.last_command_ns = stamp_ns
            self.last_command_wall = now
            self._wait_said = False
            self.latest_tau = tau
            if self.fault:
                self.fault = False
                self.out.log("info", "controller is back: commands resumed")
                if self.lockstep:
                    self._stepping(False)
                    self._step(tau)
                return None
            if self.lockstep and self.started:
                self._step(tau)
            elif not self.lockstep and self.started and not self.stopped and not self.stepping_on:
                self.start_wall = now  # the first command: real time starts now
                self._stepping(True)
            return None

    def reject(self) -> None:
        """Count a command that could not even be parsed."""
        with self.lock:
            self.stats.rejected += 1

    def realtime_tick(self) -> None:
        """One wall-clock period: the latest command held, or the safe torque in a
        fault.  Does nothing where no real-time step is due (lockstep without a fault,
        before the start, after the stop)."""
        with self.lock:
            if not self.started or self.stopped or self.holding:
                return
            if self.fault:
                ph = self.physics
                tau = safe_torque(ph.arm.gravity_torques(ph.q), ph.qd, self.safe_damping)
            elif self.lockstep or not self.stepping_on:
                return  # lockstep steps on commands (a tick raced the resume), and real
                # time waits for the first one
            else:
                if self.clock() - self.last_command_wall > self.command_timeout:
                    return  # the watch declares the fault
                tau = self.latest_tau
            self._step(tau)

    # ------------------------------------------------------------------ internals
    def _stepping(self, on: bool) -> None:
        self.stepping_on = on
        self.out.stepping(on)

    def _step(self, tau) -> None:
        ph = self.physics
        if self.stop_time > 0.0 and ph.t >= self.stop_time - 0.5 * ph.dt:
            if not self.stopped:
                self.stopped = True
                self.stop_wall = self.clock()
                self._stepping(False)
                self.out.log(
                    "info",
                    f"stop_time {self.stop_time:g} s reached after {self.stats.ticks} ticks: holding",
                )
            return
        ph.advance(tau)
        self.stats.ticks += 1
        if self._held_here():
            self.holding = True
            self.out.log("info", f"holding at t = {ph.t:.6f} s (hold_at): the state waits")
            return
        self._publish()

    def _publish(self) -> None:
        stamp = self.stamp_ns
        self.out.state(stamp, self.stats.ticks)
        self.stats.published += 1
        self._sent[stamp] = self.clock()
        self._sent_order.append(stamp)
        if len(self._sent_order) > SENT_KEPT:
            self._sent.pop(self._sent_order.popleft(), None)

    # ------------------------------------------------------------------ figures
    def rate(self) -> float:
        """Ticks per wall second since the start (to the stop, once stopped)."""
        if self.start_wall is None:
            return 0.0
        end = self.stop_wall if self.stop_wall is not None else self.clock()
        return self.stats.ticks / max(end - self.start_wall, 1e-9)

    def latency(self, pct: float, values: np.ndarray | None = None) -> float:
        """Percentile of the state-to-command latency [us] (wall time), of ``values`` (a
        snapshot: ``stats.latencies.values()``, taken under the lock) or of all kept."""
        lat = self.stats.latencies.values() if values is None else values
        return float(np.percentile(lat, pct) * 1e6) if len(lat) else float("nan")

    def answered(self) -> float:
        """The fraction of published states that their own command answered."""
        s = self.stats
        return s.answered / s.published if s.published else float("nan")

    def status(self) -> str:
        if self.stopped:
            return "stopped"
        if self.fault:
            return "fault"
        if self.holding:
            return "holding"
        return "running" if self.started else "waiting"
