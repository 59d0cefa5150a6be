"""The trajectory's publishing schedule, pure (no ROS): when each setpoint goes out.

:class:`SetpointSchedule` is what the trajectory node does with what it hears,
and what the offline runner drives through its in-memory transport:

* **Start.**  The first state's joint angles start the trajectory from the
  measured values (``measure``: the angles and the arm's forward kinematics of
  them, :func:`~arm_control.setpoints.measured_start`), and the setpoint for that
  state goes out at once.
* **Period.**  The control period is learned as the smallest step between two
  consecutive states (a dropped or late state only makes a step longer); when
  it shrinks, the setpoints are republished on the finer grid.
* **Ahead, on states.**  It keeps the setpoints of the next ``lookahead``
  periods published, topped up in bursts of half that, so in lockstep the
  setpoint a controller needs is out before the state it answers.
* **Ahead, on /clock.**  Once the period is known (``CLOCK_DRIVEN_AFTER_STEPS``
  states) and /clock comes at most ``CLOCK_DRIVEN_MAX_TICKS`` periods apart, it
  tops up on /clock instead (:attr:`SetpointSchedule.clock_driven`: the node then
  stops listening to states).  The interval is the smallest seen: a /clock
  message it was too busy to take never makes it publish further ahead.
* **A /clock far from this graph's time** (``FOREIGN_CLOCK_NS``) is another graph's and
  drives nothing.  But a trajectory that was itself stopped a while (a stalled process,
  a machine that froze it) finds every /clock far from the last one it took: after
  ``RESYNC_AFTER_FAR_CLOCKS`` of them in a row it listens to the states again, which
  say which graph they are of, takes this graph's time from them, and so its clock.
* **A reader that matched late.**  :meth:`SetpointSchedule.republish` sends the
  setpoints from the last state heard to the newest published again: the node calls
  it when its writer matches another reader, which a volatile reader needs (it gets
  nothing sent before it matched), so a controller whose reader the trajectory's
  writer matched after the start does not wait out its timeout for them.  The same
  stamps and values again: a reader keeps one setpoint per stamp.
* **Stop.**  Past ``stop_time`` nothing more is published (:attr:`stopped`; the node
  then leaves the topic, so a controller that waits while setpoints are published
  hears the end).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from arm_control.goals import GoalError
from arm_control.setpoints import SetpointGenerator
from arm_msgs_py.reference import Reference

__all__ = [
    "CLOCK_DRIVEN_AFTER_STEPS",
    "CLOCK_DRIVEN_MAX_TICKS",
    "RESYNC_AFTER_FAR_CLOCKS",
    "ScheduleOutputs",
    "SetpointSchedule",
]

CLOCK_DRIVEN_MAX_TICKS = 100  # /clock at most this many periods apart: driven by /clock
CLOCK_DRIVEN_AFTER_STEPS = 20  # states seen (for the period) before it is driven by /clock
# a /clock this far [ns] from this graph's last one (before the first, from its newest state)
# is another graph's (/clock has no header to carry the graph's identity): a stray
# simulator's clock must not drive the setpoints
FOREIGN_CLOCK_NS = 1_000_000_000
# this many /clock messages in a row far from this graph's last one: this graph's time moved
# on while the trajectory did not take it (it was stopped); the states tell it again
RESYNC_AFTER_FAR_CLOCKS = 20


class ScheduleOutputs(Protocol):
    def setpoint(self, stamp_ns: int, ref: Reference) -> None:
        """Publish the setpoint for the state stamped ``stamp_ns``."""

    def log(self, level: str, message: str) -> None:
        """``level``: ``info``, ``warning`` or ``error``."""


class SetpointSchedule:
    """When the setpoints of a :class:`SetpointGenerator` go out (see the module doc).

    ``stop_time`` [s]: no setpoint for a later time is published (0: never stops);
    ``lookahead``: periods kept published ahead;
    ``measure``: the measured values of the coordinates from the first state's joint
    angles (:func:`~arm_control.setpoints.measured_start` with the arm).
    """

    def __init__(
        self,
        generator: SetpointGenerator,
        out: ScheduleOutputs,
        *,
        lookahead: int,
        measure: Callable[[np.ndarray], Reference],
        stop_time: float = 0.0,
    ) -> None:
        self.generator = generator
        self.out = out
        self.lookahead = int(lookahead)
        self.stop_time = float(stop_time)
        self.measure = measure
        self.stopped = False
        self.clock_driven = False
        self.dt_ns: int | None = None  # the control period (the smallest state step seen)
        self.steps_seen = 0
        self.prev_ns: int | None = None
        self.published_ns = -1
        self.last_clock_ns: int | None = None
        self.clock_interval: int | None = None
        self.far_clocks = 0  # /clock messages in a row far from this graph's time

    @property
    def started(self) -> bool:
        return self.generator.started

    @property
    def wants_states(self) -> bool:
        """States still drive it (before the start they must carry joint angles)."""
        return not self.clock_driven

    # ------------------------------------------------------------------ events
    def period(self, dt_ns: int) -> None:
        """The control period, told ahead of the states (the simulator's
        ``control_period``, from its configuration): the start then publishes the whole
        lookahead at once, so that a real-time loop has its first setpoints before it
        needs them.  The states still have the last word (a smaller step wins)."""
        if dt_ns > 0 and self.dt_ns is None:
            self.dt_ns = int(dt_ns)
            if self.started:
                self._publish_ahead(max(self.published_ns, 0))

    def state(self, stamp_ns: int, q: np.ndarray | None = None) -> None:
        """A state stamped ``stamp_ns``; its joint angles ``q`` are needed until the start."""
        if not self.started:
            if q is None:
                raise ValueError("the first state must carry the joint angles")
            self._note_period(stamp_ns)
            self._start(stamp_ns, np.array(q, dtype=float))
            return
        self._note_period(stamp_ns)
        dt_ns = self.dt_ns
        if dt_ns is not None:
            ahead = self.lookahead
            if self.published_ns < stamp_ns + dt_ns * max(1, ahead // 2):
                k = stamp_ns if self.published_ns < stamp_ns else self.published_ns + dt_ns
                while k <= stamp_ns + dt_ns * ahead:
                    self._publish(k)
                    k += dt_ns

    def clock(self, now_ns: int) -> None:
        """A /clock message."""
        ref = self.last_clock_ns if self.last_clock_ns is not None else self.prev_ns
        if ref is None or abs(now_ns - ref) > self._foreign_clock_ns():
            # before this graph's first state nothing tells whose it is; after, one far
            # from this graph's time is another graph's clock on the domain
            if self.clock_driven:
                self.far_clocks += 1
                if self.far_clocks >= RESYNC_AFTER_FAR_CLOCKS:
                    self._resync(now_ns, ref)
            return
        self.far_clocks = 0
        last, self.last_clock_ns = self.last_clock_ns, now_ns
        dt = self.dt_ns
        if not self.started or dt is None or last is None or now_ns <= last:
            return
        if not self.clock_driven and self.steps_seen < CLOCK_DRIVEN_AFTER_STEPS:
            return  # the period is not yet known well enough
        seen = -(-(now_ns - last) // dt)  # periods between the two, rounded up
        interval = self.clock_interval = min(self.clock_interval or seen, seen)
        if not self.clock_driven:
            if interval > CLOCK_DRIVEN_MAX_TICKS:
                return  # too far apart to run on: the states drive it
            self.clock_driven = True
            self.out.log(
                "info",
                f"/clock every {interval} periods of {dt / 1e6:g} ms: topping setpoints up on "
                "/clock from now on",
            )
        ahead = max(self.lookahead, 2 * interval)
        k = max(now_ns, self.published_ns + dt)
        while k <= now_ns + dt * ahead and not self.stopped:
            self._publish(k)
            k += dt

    def republish(self) -> int:
        """The setpoints from the last state or /clock heard (or the start) up to the
        newest published, again (module doc); how many.  (Driven by /clock it hears no
        states: from the last one it would send the whole run again, and a burst that
        long overflows the reader it is for.)"""
        if not self.started or self.dt_ns is None or self.published_ns < 0:
            return 0
        dt = self.dt_ns
        k = self.prev_ns if self.prev_ns is not None else self.published_ns
        if self.last_clock_ns is not None and self.last_clock_ns > k:
            k = min(self.last_clock_ns, self.published_ns)  # states before it are answered
        sent = 0
        while k <= self.published_ns:
            self.out.setpoint(k, self.generator.sample(k / 1e9))
            sent += 1
            k += dt
        return sent

    def publishes_at(self, t: float) -> bool:
        """Whether a setpoint for time ``t`` [s] is published (``stop_time``)."""
        return self.stop_time <= 0.0 or t <= self.stop_time + 1e-12

    def inputs_of_state(self, stamp_ns: int, q, clock: bool) -> list:
        """What this schedule hears of one state the simulator publishes, as calls, in the
        order the graph delivers them: the state while it wants states, ``/clock`` when
        the state goes out with one (``clock``).  The node subscribes by the same rule;
        the offline loop and the tests deliver these."""
        calls: list = []
        if self.wants_states:
            calls.append((self.state, stamp_ns, q))
        if clock:
            calls.append((self.clock, stamp_ns))
        return calls

    def replan(self, plan) -> tuple[float, object]:
        """Re-plan from :meth:`replan_from`: ``plan(trajectory, t)`` gives the new
        trajectory (the setpoints before ``t`` stay as they were published), which is
        swapped in; returns ``(t, new)``.  GoalError (from ``plan``, or before the start)
        leaves the plan as it is."""
        if not self.started or self.dt_ns is None:
            raise GoalError("the trajectory has not started yet")
        t = self.replan_from()
        new = plan(self.generator.trajectory, t)
        self.generator.trajectory = new
        return t, new

    def replan_from(self) -> float:
        """The time [s] a re-plan starts from: the last setpoint published (those before
        it stay as they are)."""
        return max(self.published_ns, self.prev_ns or 0) / 1e9

    # ------------------------------------------------------------------ internals
    def _start(self, stamp_ns: int, q: np.ndarray) -> None:
        self.generator.start(self.measure(q))
        self.out.log("info", f"started at t = {stamp_ns / 1e9:.6f} s from the measured state")
        self._publish(stamp_ns)
        if self.dt_ns is not None:  # the period is known: the whole lookahead now
            self._publish_ahead(stamp_ns)

    def _publish_ahead(self, stamp_ns: int) -> None:
        """The setpoints after the one published, to ``lookahead`` periods past ``stamp_ns``."""
        dt_ns = self.dt_ns
        k = self.published_ns + dt_ns
        while k <= stamp_ns + dt_ns * self.lookahead and not self.stopped:
            self._publish(k)
            k += dt_ns

    def _resync(self, now_ns: int, ref: int) -> None:
        """Every /clock lately was far from the last one taken: listen to the states again
        (module doc); the next /clock near their time drives the schedule again."""
        self.out.log(
            "warning",
            f"{self.far_clocks} /clock messages in a row over "
            f"{self._foreign_clock_ns() / 1e9:g} s from this graph's last one "
            f"(t = {ref / 1e9:.3f} s; the newest t = {now_ns / 1e9:.3f} s): its time moved "
            "on while the trajectory did not take it, or another graph's clock is all that "
            "comes; listening to the states again for this graph's time",
        )
        self.clock_driven = False
        self.last_clock_ns = None
        self.far_clocks = 0

    def _foreign_clock_ns(self) -> int:
        """How far [ns] a /clock may be from this graph's last one (its states' before):
        FOREIGN_CLOCK_NS, or four of its intervals if they are longer."""
        dt = self.dt_ns or 0
        return max(FOREIGN_CLOCK_NS, 4 * dt * (self.clock_interval or CLOCK_DRIVEN_MAX_TICKS))

    def _note_period(self, stamp_ns: int) -> None:
        if self.prev_ns is not None and stamp_ns > self.prev_ns:
            step = stamp_ns - self.prev_ns
            self.steps_seen += 1
            if self.dt_ns is None or step < self.dt_ns:
                self.dt_ns = step
                self.published_ns = min(self.published_ns, stamp_ns - 1)
        self.prev_ns = stamp_ns

    def _publish(self, stamp_ns: int) -> None:
        if stamp_ns <= self.published_ns or self.stopped:
            return
        t = stamp_ns / 1e9
        if not self.publishes_at(t):
            self.stopped = True
            self.out.log("warning", f"stop_time {self.stop_time:g} s: publishing no more setpoints")
            return
        self.out.setpoint(stamp_ns, self.generator.sample(t))
        self.published_ns = stamp_ns
