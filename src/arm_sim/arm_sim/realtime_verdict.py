"""Whether real time held: a run's figures against the goals (pure: no ROS import).

A real-time run *held* when, over the whole run,

* at most :attr:`RealTimeGoals.late_share` of its ticks were late (a step that started
  more than one control period after its deadline);
* the state-to-command latency's p99 was within one control period (the answer came
  before the next step needed it);
* at least :attr:`RealTimeGoals.answered` of its states were answered by their own
  command, while still current.

docs/realtime.md states the same goals and what each mode measures against them.  The
simulator puts the verdict on ``/diagnostics`` (``real_time``) and bringup prints it in
its summary, with the figures it rests on.
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = [
    "GOALS",
    "RealTimeFigures",
    "RealTimeGoals",
    "figure_lines",
    "verdict",
    "verdict_text",
]


class RealTimeGoals(NamedTuple):
    late_share: float = 0.005  # late ticks / ticks, at most
    p99_periods: float = 1.0  # state-to-command p99, at most, in control periods
    answered: float = 0.99  # states answered in their own period, at least


GOALS = RealTimeGoals()


class RealTimeFigures(NamedTuple):
    """What the simulator measured over a real-time run."""

    ticks: int
    late: int  # ticks that started more than one period late
    p50_us: float  # state-to-command latency percentiles [us] (NaN: none answered)
    p99_us: float
    answered: float  # share of states answered by their own command [0, 1] (NaN: none)
    worst_us: float  # the latest start of a tick after its deadline [us]
    worst_at_s: float  # the sim time of that tick [s]
    period_s: float  # the control period [s]


def verdict(f: RealTimeFigures, goals: RealTimeGoals = GOALS) -> tuple[bool, list[str]]:
    """``(held, reasons)``: every goal the figures missed, each with its figure."""
    if f.ticks <= 0:
        return False, ["no tick was stepped"]
    reasons = []
    share = f.late / f.ticks
    if share > goals.late_share:
        reasons.append(
            f"{f.late} late ticks ({100 * share:.2f} %, goal <= {100 * goals.late_share:g} %)"
        )
    bound_us = goals.p99_periods * f.period_s * 1e6
    if not math.isfinite(f.p99_us):
        reasons.append("no state was answered (no state-to-command latency)")
    elif f.p99_us > bound_us:
        reasons.append(
            f"state-to-command p99 {f.p99_us / 1e3:.2f} ms (goal <= {bound_us / 1e3:g} ms, "
            "one period)"
        )
    if math.isfinite(f.answered) and f.answered < goals.answered:
        reasons.append(
            f"{100 * f.answered:.1f} % of states answered in their own period (goal >= "
            f"{100 * goals.answered:g} %)"
        )
    return not reasons, reasons


def verdict_text(f: RealTimeFigures, goals: RealTimeGoals = GOALS) -> str:
    """``real time held`` or ``real time did not hold: ...``."""
    held, reasons = verdict(f, goals)
    return "real time held" if held else "real time did not hold: " + "; ".join(reasons)


def figure_lines(f: RealTimeFigures) -> list[tuple[str, str]]:
    """The figures, one ``(label, text)`` a line, as the summary prints them."""
    share = 100 * f.late / f.ticks if f.ticks else 0.0
    answered = "n/a" if not math.isfinite(f.answered) else f"{100 * f.answered:.2f} %"
    return [
        (
            "late ticks",
            f"{f.late} of {f.ticks} ({share:.2f} %); the worst started {f.worst_us / 1e3:.2f} ms "
            f"late, at t = {f.worst_at_s:.3f} s",
        ),
        ("latency", f"state to command p50 {f.p50_us / 1e3:.2f} ms, p99 {f.p99_us / 1e3:.2f} ms"),
        ("answered", f"{answered} of the states in their own period"),
    ]
