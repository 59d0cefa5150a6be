"""Whether real time held (arm_sim.realtime_verdict) and bringup's summary of it."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import pytest

from arm_bringup.summary import realtime_figures, summary
from arm_msgs_py import diagnostics as diag
from arm_sim.realtime_verdict import GOALS, RealTimeFigures, figure_lines, verdict, verdict_text

GOOD = RealTimeFigures(
    ticks=5000, late=10, p50_us=107.0, p99_us=590.0, answered=0.999, worst_us=2700.0,
    worst_at_s=3.762, period_s=0.001,
)  # fmt: skip


def test_a_run_within_every_goal_held():
    assert verdict(GOOD) == (True, [])
    assert verdict_text(GOOD) == "real time held"


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"late": 26}, "26 late ticks (0.52 %, goal <= 0.5 %)"),
        ({"p99_us": 1200.0}, "state-to-command p99 1.20 ms (goal <= 1 ms, one period)"),
        ({"answered": 0.616}, "61.6 % of states answered in their own period (goal >= 99 %)"),
        ({"p99_us": math.nan, "answered": math.nan}, "no state was answered"),
        ({"ticks": 0}, "no tick was stepped"),
    ],
)
def test_each_missed_goal_is_named_with_its_figure(change, reason):
    held, reasons = verdict(GOOD._replace(**change))
    assert not held and any(r.startswith(reason) for r in reasons), reasons
    assert verdict_text(GOOD._replace(**change)).startswith("real time did not hold: ")


def test_the_p99_goal_is_one_period_of_the_run():
    slow = GOOD._replace(period_s=0.002, p99_us=1900.0)
    assert verdict(slow)[0] and not verdict(slow._replace(p99_us=2100.0))[0]
    assert GOALS.p99_periods == 1.0


def test_the_figures_read_back_from_the_simulators_diagnostics_values():
    values = {
        diag.TICKS: "5000", diag.LATE_TICKS: "10", diag.LATENCY_P50_US: "107",
        diag.LATENCY_P99_US: "590", diag.ANSWERED: "0.99900", diag.MAX_LATENESS_US: "2700",
        diag.WORST_TICK_S: "3.762000",
    }  # fmt: skip
    assert realtime_figures(values, 0.001) == GOOD
    assert realtime_figures({}, 0.001) is None
    (l0, late), (_, latency), (_, answered) = figure_lines(GOOD)
    assert (l0, late) == (
        "late ticks",
        "10 of 5000 (0.20 %); the worst started 2.70 ms late, at t = 3.762 s",
    )
    assert "p50 0.11 ms, p99 0.59 ms" in latency and "99.90 %" in answered


def _run(realtime: bool):
    args = SimpleNamespace(scenario="q5.yaml", record=None)
    return SimpleNamespace(args=args, mode="composed", duration=5.0, dt=0.001, realtime=realtime)


def _watcher(values):
    return SimpleNamespace(
        sim_time=5.0, rate=994.0, faults=0, setpoint_timeouts=0, simulator_values=values
    )


def test_the_summary_of_a_real_time_run_gives_the_figures_and_the_verdict(capsys):
    values = {diag.TICKS: "5000", diag.LATE_TICKS: "129", diag.LATENCY_P50_US: "700",
              diag.LATENCY_P99_US: "48804", diag.ANSWERED: "0.616",
              diag.MAX_LATENESS_US: "11246", diag.WORST_TICK_S: "3.76"}  # fmt: skip
    summary(_run(True), _watcher(values), 6.0, {"simulator": 0}, True)
    out = capsys.readouterr().out
    line = re.search(r"verdict +(.*)", out).group(1)
    assert line.startswith("real time did not hold: 129 late ticks (2.58 %")
    assert "p99 48.80 ms" in line and "61.6 % of states" in line
    assert "the worst started 11.25 ms late, at t = 3.760 s" in out
    summary(_run(True), _watcher({**values, diag.LATE_TICKS: "3", diag.LATENCY_P99_US: "400",
                                  diag.ANSWERED: "1.0"}), 6.0, {}, True)  # fmt: skip
    assert "verdict    real time held" in capsys.readouterr().out


def test_a_lockstep_summary_gives_the_rate_and_no_verdict(capsys):
    summary(_run(False), _watcher({}), 6.0, {}, True)
    out = capsys.readouterr().out
    assert "994 ticks/s once running, 0.99x real time" in out and "verdict" not in out
