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

import queue
import threading
from collections.abc import Callable

from arm_msgs_py.realtime import name_thread, set_fifo

__all__ = ["Handoff"]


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
        # batches handed over and batches finished (run to their last call): flush() waits
        # for the two to meet, so it never reports idle while a batch still runs
        self._done = 0
        self._finished = threading.Condition()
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
        self.sent += 1  # the sender's own counter (one thread, or under its lock)
        self._queue.put(batch)
        return True

    def take(self) -> list[tuple[Callable, tuple]]:
        """This tick's batch, taken back (the caller runs it itself, on its own thread)."""
        batch, self._batch = self._batch, []
        return batch

    @property
    def backlog(self) -> int:
        """Batches handed over and not run yet."""
        return self._queue.qsize()

    def flush(self, timeout: float = 2.0) -> bool:
        """Wait until every batch handed over has run to its end (at most ``timeout`` s);
        True if so.  Call it from the thread that sends."""
        self.send()
        target = self.sent
        with self._finished:
            return self._finished.wait_for(lambda: self._done >= target, timeout)

    def close(self, timeout: float = 2.0) -> None:
        """Run what was handed over (at most ``timeout`` s), then end the thread; later
        batches are dropped."""
        self.send()
        self._closed = True
        self._queue.put(None)
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _loop(self) -> None:
        name_thread(self._thread.name)
        self.priority_error = set_fifo(self.priority)
        q = self._queue
        while True:
            batch = q.get()
            if batch is None:
                return
            for fn, args in batch:
                try:
                    fn(*args)
                    self.run += 1
                except Exception as exc:  # a publish that failed: counted, the rest go on
                    self.errors += 1
                    self.last_error = f"{type(exc).__name__}: {exc}"
            with self._finished:  # the publishing thread is this counter's one writer
                self._done += 1
                self._finished.notify_all()
