"""The machine's real-time floor: a bare Python loop under SCHED_FIFO that wakes every
1 ms on absolute deadlines and does nothing (``python bench/floor.py SECONDS``).  What it
prints (JSON: wake-ups, the share late by more than one period, the p99 and the worst
lateness) is what no loop in Python can beat on this machine; make bench's real-time
goals are stated against it."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "arm_msgs_py"))

from arm_msgs_py.realtime import SWITCH_INTERVAL_S, set_fifo  # noqa: E402

PERIOD = 1e-3
PRIORITY = 50  # the simulator's stepping thread's (realtime_priority)


def floor(seconds: float) -> dict[str, float]:
    import numpy as np

    sys.setswitchinterval(SWITCH_INTERVAL_S)
    error = set_fifo(PRIORITY)
    n = int(round(seconds / PERIOD))
    lateness = np.empty(n)
    deadline = time.monotonic()
    for k in range(n):
        now = time.monotonic()
        if now < deadline:
            time.sleep(deadline - now)
            now = time.monotonic()
        lateness[k] = now - deadline
        deadline += PERIOD
        if now - deadline > PERIOD:  # fell behind: skip whole periods, as DeadlineLoop
            deadline += PERIOD * int((now - deadline) / PERIOD)
    return {
        "wakeups": float(n),
        "late_pct": 100.0 * float(np.mean(lateness > PERIOD)),
        "p99_us": 1e6 * float(np.percentile(lateness, 99)),
        "worst_us": 1e6 * float(lateness.max()),
        "fifo": error is None,
    }


if __name__ == "__main__":
    print(json.dumps(floor(float(sys.argv[1]) if len(sys.argv) > 1 else 5.0)))
