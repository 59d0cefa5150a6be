"""A bounded hand-off from a real-time thread to a publishing thread (pure: threading only).

The stepping thread of a real-time simulator must never wait on the transport: a
publish can block (a reliable writer whose history is full, a network interface
that went away), and a publish that runs on the stepping thread takes its time
out of the period.  :class:`Handoff` takes the publications of one tick as plain
calls with copied arguments (:meth:`Handoff.defer`), and hands the tick's batch
over at the end of the tick (:meth:`Handoff.send`), when the stepping thread is
about to sleep until its next deadline: the publishing thread then runs in the
rest of the period instead of taking the interpreter from the tick in the middle.

The queue is bounded: when the publishing thread is ``capacity`` batches behind
(it is stuck), a new batch is dropped and counted (:attr:`dropped`), never
waited for.  A publication that raises is counted (:attr:`errors`, the last
reason in :attr:`last_error`) and the thread goes on.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable

__all__ = ["Handoff", "set_fifo_priority"]


def set_fifo_priority(priority: int) -> str | None:
    """Run the calling thread under SCHED_FIFO at ``priority`` (Linux; 0: leave it); the
    processes it starts do not inherit it (SCHED_RESET_ON_FORK).  Returns None, or why it
    could not (no permission, not Linux)."""
    if priority <= 0:
        return None
    try:
        # a child process started from this thread runs at normal priority again
        policy = os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0)
        os.sched_setscheduler(0, policy, os.sched_param(int(priority)))
    except (AttributeError, OSError) as exc:
        return f"SCHED_FIFO priority {priority} not set ({exc}): normal scheduling"
    return None


class Handoff:
    """Batches of calls, run in order on a thread of their own (see the module doc)."""

    def __init__(self, capacity: int = 1000, name: str = "publisher", priority: int = 0) -> None:
        if capacity < 1:
            raise ValueError(f"capacity: must be >= 1 batch, got {capacity!r}")
        self.capacity = int(capacity)
        self.sent = 0  # batches handed over
        self.dropped = 0  # batches dropped because the thread was capacity behind
        self.dropped_calls = 0
        self.run = 0  # calls run
        self.errors = 0  # calls that raised
        self.last_error = ""
        self._batch: list[tuple[Callable, tuple]] = []
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._idle = threading.Event()
        self._idle.set()
        self._closed = False
        # a thread that takes the interpreter lock from a real-time thread's process must
        # not be preempted while it holds it: a priority of its own (below the stepping's)
        self.priority = int(priority)
        self.priority_error: str | None = None
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def defer(self, fn: Callable, *args) -> None:
        """Add ``fn(*args)`` to this tick's batch (the caller owns the batch: one thread,
        or under the caller's lock).  The arguments must not change after this call."""
        self._batch.append((fn, args))

    def send(self) -> bool:
        """Hand this tick's batch over; never waits.  False if it was dropped (the
        publishing thread is :attr:`capacity` batches behind)."""
        batch = self._batch
        if not batch:
            return True
        self._batch = []
        if self._closed or self._queue.qsize() >= self.capacity:
            self.dropped += 1
            self.dropped_calls += len(batch)
            return False
        self._idle.clear()
        self._queue.put(batch)
        self.sent += 1
        return True

    @property
    def backlog(self) -> int:
        """Batches handed over and not run yet."""
        return self._queue.qsize()

    def flush(self, timeout: float = 2.0) -> bool:
        """Wait until every batch handed over has run (at most ``timeout`` s); True if so."""
        self.send()
        return self._idle.wait(timeout) and self._queue.empty()

    def close(self, timeout: float = 2.0) -> None:
        """Run what was handed over (at most ``timeout`` s), then end the thread; later
        batches are dropped."""
        self.send()
        self._closed = True
        self._queue.put(None)
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _loop(self) -> None:
        self.priority_error = set_fifo_priority(self.priority)
        q = self._queue
        while True:
            batch = q.get()
            if batch is None:
                self._idle.set()
                return
            for fn, args in batch:
                try:
                    fn(*args)
                    self.run += 1
                except Exception as exc:  # a publish that failed: counted, the rest go on
                    self.errors += 1
                    self.last_error = f"{type(exc).__name__}: {exc}"
            if q.empty():
                self._idle.set()
