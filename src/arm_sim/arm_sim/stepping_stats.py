"""The simulator's counters and its latency window (:class:`SteppingStats`), which the
stepping core writes on the stepping thread under its lock."""

from __future__ import annotations

import numpy as np

__all__ = ["SteppingStats", "Window"]


class Window:
    """The last ``size`` values in a preallocated array: :meth:`append` is O(1) and
    allocates nothing (it runs on the stepping thread, under the core's lock), and
    :meth:`values` is one array copy, so the percentiles are computed from a snapshot
    outside the lock (sorting 100,000 samples under it stalled the stepping once a
    second)."""

    def __init__(self, size: int) -> None:
        self._a = np.empty(int(size))
        self._n = 0

    def append(self, value: float) -> None:
        self._a[self._n % len(self._a)] = value
        self._n += 1

    def __len__(self) -> int:
        return min(self._n, len(self._a))

    def __iter__(self):
        return iter(self.values())

    def values(self) -> np.ndarray:
        return self._a[: len(self)].copy()


class SteppingStats:
    """The counters the simulator reports (read under the lock, or after the run)."""

    def __init__(self) -> None:
        self.ticks = 0  # steps integrated
        self.published = 0  # states published
        self.answered = 0  # states answered by their own command while still current
        self.rejected = 0  # commands that could not be used
        self.stale = 0  # commands for a state already handled (or from before a fault)
        self.faults = 0  # faults (real time: command timeouts; lockstep: controller gone)
        self.latencies = Window(100_000)  # state -> its command [s], the newest
