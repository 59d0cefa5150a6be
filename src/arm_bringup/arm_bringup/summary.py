"""The summary bringup prints at the end of a run."""

from __future__ import annotations

import signal
from pathlib import Path

__all__ = ["summary"]


def summary(run, watcher, wall: float, statuses: dict[str, int | None], reached: bool) -> None:
    ticks = int(round(watcher.sim_time / run.dt)) if run.dt else 0
    print("bringup summary")
    print(f"  scenario   {run.args.scenario}  ({run.mode})")
    print(
        f"  sim time   {watcher.sim_time:.3f} s of {run.duration:g} s ({'reached' if reached else 'NOT reached'})"
    )
    print(f"  wall time  {wall:.2f} s in all (start-up and shutdown included), {ticks} ticks")
    print(
        f"  rate       {watcher.rate:.0f} ticks/s once running, {watcher.rate * run.dt:.2f}x real time"
    )
    print(
        f"  waits      {watcher.faults} command timeout(s) (safe torque), "
        f"{watcher.setpoint_timeouts} setpoint wait(s) timed out"
    )
    if run.args.record:
        code = statuses.get("recorder")
        ok = code in (0, -signal.SIGINT) and (Path(run.args.record) / "metadata.yaml").is_file()
        print(
            f"  recorded   {run.args.record}"
            if ok
            else f"  recording  FAILED (recorder exit {code}): {run.args.record} is not a finished bag"
        )
    for name, code in statuses.items():
        print(f"  {name:<11} exit {code}")
