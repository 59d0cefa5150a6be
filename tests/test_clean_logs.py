"""A run that goes as planned logs no warning and no error: by hand (the nodes one by one,
the simulator holding at its stop_time for longer than the controller's state timeout)
and through bringup."""

from __future__ import annotations

import re

import pytest

from rosgraph import FIXTURES, ros2, scenario_node, stop_all

pytestmark = pytest.mark.ros

Q4 = FIXTURES / "q4_task_hierarchy.yaml"
ALARM = re.compile(r"^\[(WARN|ERROR|FATAL)\]", re.MULTILINE)


def test_a_by_hand_run_that_holds_at_its_stop_time_says_so_at_info_only(tmp_path):
    ctrl = scenario_node("arm_control", "controller", tmp_path, Q4, "state_timeout:=0.5")
    traj = scenario_node("arm_control", "trajectory", tmp_path, Q4)
    sim = scenario_node(
        "arm_sim", "simulator", tmp_path, Q4, "stop_time:=0.5", "wait_for_subscribers:=2"
    )
    try:
        assert sim.wait_for("reached after", 120.0), sim.text()
        # the state timeout (0.5 s) passes with the simulator holding
        assert ctrl.wait_for("simulator holding at stop_time 0.5 s", 30.0), ctrl.text()
    finally:
        codes = stop_all(sim, ctrl, traj)
    assert codes == [0, 0, 0]
    for proc in (sim, ctrl, traj):
        assert not ALARM.search(proc.text()), proc.text()
    assert "simulator lost" not in ctrl.text()


def test_a_bringup_run_logs_no_warning_or_error():
    """(Its nodes log at INFO: see the test of --quiet below.)"""
    res = ros2(
        "run", "arm_bringup", "bringup", str(Q4), "--duration", "0.5", "--separate", timeout=240
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert not ALARM.search(res.stderr), res.stderr[-3000:]
    assert "real time" in res.stdout  # the summary is there


@pytest.mark.parametrize("mode", [["--separate"], []])
def test_bringup_quiet_shows_the_summary_and_none_of_the_nodes_info(mode):
    res = ros2(
        "run", "arm_bringup", "bringup", str(Q4), "--duration", "0.3", "--quiet", *mode,
        timeout=240,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert "bringup summary" in res.stdout and "(reached)" in res.stdout
    assert not re.search(r"^\[(INFO|WARN)\]", res.stderr, re.MULTILINE), res.stderr[-3000:]
    loud = ros2("run", "arm_bringup", "bringup", str(Q4), "--duration", "0.3", *mode, timeout=240)
    assert re.search(r"^\[INFO\] \[\d+\.\d+\] \[simulator\]", loud.stderr, re.MULTILINE)
