"""A loop on absolute deadlines, on its own thread (pure: threading and time only).

:class:`DeadlineLoop` calls a function at ``t0 + k * period`` of the monotonic
clock.  Each deadline is computed from the anchor, never from when the last
call happened, so the loop does not drift; a call that starts more than one
period after its deadline is *late*, and whole periods it fell behind are
*skipped* (counted, not made up in a burst).  The simulator's real-time mode
steps on it, off the executor thread, so a busy callback (a command arriving,
a diagnostics message) does not delay a step; with a ``priority`` the thread
runs under SCHED_FIFO, as ros2_control's update loop does, so that other
processes do not delay it either.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from arm_msgs_py.realtime import name_thread, set_fifo

__all__ = ["DeadlineLoop"]


class DeadlineLoop:
    """Calls ``fn()`` every ``period`` seconds while started (see the module doc).

    :meth:`stop` returns once no call is running and none will start; it may be
    called from ``fn`` itself.  :meth:`close` ends the thread.  ``stamp()``, if given,
    is read at each new worst lateness (:attr:`max_lateness_stamp`: where in the run).
    """

    def __init__(
        self,
        period: float,
        fn: Callable[[], None],
        name: str = "deadline-loop",
        priority: int = 0,
        on_priority_error: Callable[[str], None] | None = None,
        stamp: Callable[[], float] | None = None,
    ) -> None:
        if not period > 0.0:
            raise ValueError(f"period: must be > 0 [s], got {period!r}")
        self.period = float(period)
        self.fn = fn
        self.priority = int(priority)  # SCHED_FIFO priority of the thread; 0: normal
        self._on_priority_error = on_priority_error
        self.late = 0  # calls that started more than one period after their deadline
        self.skipped = 0  # whole periods skipped after falling behind
        self.max_lateness = 0.0  # [s] the worst start after a deadline
        self.max_lateness_at = 0.0  # [s] when it was (time.monotonic: system-wide)
        self.max_lateness_stamp = 0.0  # stamp() then (the simulator's: its sim time [s])
        self._stamp = stamp
        self._go = threading.Event()
        self._closed = False
        self._lock = threading.RLock()  # held while fn runs
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    @property
    def running(self) -> bool:
        return self._go.is_set()

    def start(self) -> None:
        """Start calling, the first deadline now."""
        self._go.set()

    def pause(self) -> None:
        """Stop calling, without waiting for a call in progress (it may still finish)."""
        self._go.clear()

    def stop(self) -> None:
        self._go.clear()
        with self._lock:  # wait for a call in progress (re-entrant from fn itself)
            pass

    def close(self) -> None:
        self._closed = True
        self.stop()
        self._go.set()  # wake the thread so it sees closed
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)

    def _set_priority(self) -> None:
        """Run this thread under SCHED_FIFO at :attr:`priority` (Linux), if allowed."""
        error = set_fifo(self.priority)
        if error is not None:  # no permission, or not Linux
            self.priority = 0
            if self._on_priority_error is not None:
                self._on_priority_error(error)

    def _run(self) -> None:
        name_thread(self._thread.name)
        self._set_priority()
        period = self.period
        while not self._closed:
            if not self._go.wait(timeout=0.1):
                continue
            deadline = time.monotonic()
            while not self._closed:
                now = time.monotonic()
                if now < deadline:
                    time.sleep(deadline - now)
                    now = time.monotonic()
                behind = now - deadline
                if behind > self.max_lateness:
                    self.max_lateness, self.max_lateness_at = behind, now
                    if self._stamp is not None:
                        self.max_lateness_stamp = self._stamp()
                if behind > period:
                    self.late += 1
                    skip = int(behind / period)
                    self.skipped += skip
                    deadline += skip * period
                with self._lock:
                    if not self._go.is_set() or self._closed:
                        break
                    self.fn()
                deadline += period
