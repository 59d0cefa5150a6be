"""The real-time stepping loop (arm_sim.deadline), without ROS: its semantics, not its
timing (no test asserts a timing)."""

from __future__ import annotations

import threading
import time

from arm_msgs_py import realtime
from arm_sim.deadline import DeadlineLoop


def _wait_for(cond, timeout=10.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.001)
    return cond()


def test_calls_until_stopped_and_never_after_stop_returns():
    calls = []
    loop = DeadlineLoop(0.001, lambda: calls.append(time.monotonic()))
    try:
        loop.start()
        assert _wait_for(lambda: len(calls) >= 5)
        loop.stop()
        n = len(calls)
        time.sleep(0.02)
        assert len(calls) == n and not loop.running
        loop.start()  # restartable
        assert _wait_for(lambda: len(calls) >= n + 3)
    finally:
        loop.close()
    n = len(calls)
    time.sleep(0.02)
    assert len(calls) == n


def test_stop_from_inside_the_call_and_late_calls_are_counted():
    """A call that overruns by several periods makes the next one late (counted once, the
    missed periods skipped, not made up in a burst); fn may stop the loop itself."""
    period = 0.002
    seen = []
    stopped = threading.Event()

    def fn():
        seen.append(time.monotonic())
        if len(seen) == 2:
            time.sleep(5 * period)  # overrun
        if len(seen) == 4:
            loop.stop()
            stopped.set()

    loop = DeadlineLoop(period, fn)
    try:
        loop.start()
        assert stopped.wait(10.0)
        assert len(seen) == 4
        assert loop.late >= 1 and loop.skipped >= 4
        assert loop.max_lateness >= 4 * period
    finally:
        loop.close()


def test_priority_that_cannot_be_set_falls_back_and_says_so(monkeypatch):
    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(realtime.os, "sched_setscheduler", refuse)
    said = []
    ran = threading.Event()
    loop = DeadlineLoop(0.001, ran.set, priority=50, on_priority_error=said.append)
    try:
        loop.start()
        assert ran.wait(10.0)
        assert loop.priority == 0 and len(said) == 1 and "SCHED_FIFO" in said[0]
    finally:
        loop.close()
