"""The summary bringup prints at the end of a run."""

from __future__ import annotations

import signal
from pathlib import Path

from arm_msgs_py import diagnostics as diag
from arm_sim.realtime_verdict import RealTimeFigures, figure_lines, verdict_text

__all__ = ["realtime_figures", "summary"]


def realtime_figures(values: dict[str, str], period: float) -> RealTimeFigures | None:
    """The simulator's real-time figures from its /diagnostics values (None: none yet)."""

    def number(key: str) -> float:
        try:
            return float(values[key])
        except (KeyError, ValueError):
            return float("nan")

    if diag.TICKS not in values:
        return None
    return RealTimeFigures(
        ticks=int(number(diag.TICKS)),
        late=int(number(diag.LATE_TICKS) if diag.LATE_TICKS in values else 0),
        p50_us=number(diag.LATENCY_P50_US),
        p99_us=number(diag.LATENCY_P99_US),
        answered=number(diag.ANSWERED),
        worst_us=number(diag.MAX_LATENESS_US),
        worst_at_s=number(diag.WORST_TICK_S),
        period_s=period,
    )


def summary(
    run,
    watcher,
    wall: float,
    statuses: dict[str, int | None],
    reached: bool,
    escalated: dict[str, str] | None = None,
) -> None:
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
    if run.realtime:
        figures = realtime_figures(watcher.simulator_values, run.dt)
        if figures is None:
            print("  verdict    unknown: the simulator's figures never came (/diagnostics)")
        else:
            for label, text in figure_lines(figures):
                print(f"  {label:<11}{text}")
            print(f"  verdict    {verdict_text(figures)} (the goals: docs/realtime.md)")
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
        why = (escalated or {}).get(name)
        print(f"  {name:<11} exit {code}" + (f" (stopped by {why})" if why else ""))
