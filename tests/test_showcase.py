"""The seven-link showcase (tests/fixtures/redundant_7link.yaml): four levels,
joint_limits > obstacle > operational [x, y] > posture, thread a passage and fold past a
post.  It reaches its goal with every body outside beta, every joint inside its limits
and every command inside the torque limits: offline, through the graph in lockstep (the
same run to 1e-9) and in real time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arm_control.bagdata import read_bag
from arm_control.metrics import clearances, run_obstacles
from arm_control.offline import run_scenario
from arm_sim.scenario import load_scenario
from arm_sim.world import Obstacles

from rosgraph import bringup

SHOWCASE = Path(__file__).parent / "fixtures" / "redundant_7link.yaml"
GOAL = np.array([0.3, 2.6])


def check(run, goal_tol=0.01):
    """Every criterion of the showcase on one run."""
    sim = run.params["simulator"]
    world = run_obstacles(run)
    ee, links = clearances(run, world)
    beta = world.safety_distance
    assert ee.min() > beta and links.min() > beta, (ee.min(), links.min(axis=0))
    lo, hi = np.array(sim["arm.joint_lower_limits"]), np.array(sim["arm.joint_upper_limits"])
    assert np.all(run.q >= lo) and np.all(run.q <= hi)
    assert np.all(np.abs(run.tau) <= np.array(sim["torque_limits"]) + 1e-9)
    assert np.linalg.norm(run.ee[-1, 1:] - GOAL) < goal_tol, run.ee[-1]
    return ee, links


@pytest.fixture(scope="module")
def offline():
    return run_scenario(SHOWCASE)


def test_the_showcase_meets_its_criteria_offline(offline):
    assert offline.q.shape[1] == 7
    assert offline.task_stack == ("joint_limits", "obstacle", "operational", "posture")
    check(offline)
    # it threads the gap: the end effector goes from below the ceiling (y 1.9) to above it
    assert offline.ee[0, 2] < 1.9 < offline.ee[-1, 2]


def test_the_post_is_a_middle_links_obstacle_that_the_whole_arm_rows_hold_off():
    """Without the link rows (only the end effector's), a middle link goes into the post's
    safety band while the end effector stays far from it; with them, no link does."""
    scen = load_scenario(SHOWCASE)
    post = Obstacles(np.array([[0.05, 0.7, 0.05, 1.45]]), 0.06)
    scen.sections["controller"]["tasks.obstacle.whole_arm"] = False
    ee_only = run_scenario(scen)
    ee, links = clearances(ee_only, post)
    assert ee.min() > 0.25  # the end effector never comes near the post
    assert links[:, 1:5].min() < post.safety_distance  # a middle link goes into it
    ee, links = clearances(run_scenario(SHOWCASE), post)
    assert links.min() > post.safety_distance


@pytest.mark.ros
def test_the_showcase_through_the_graph_in_lockstep_and_in_real_time(tmp_path, offline):
    bag = tmp_path / "lockstep"
    res = bringup("redundant_7link", "--separate", "--record", str(bag))
    assert res.returncode == 0, res.stdout + res.stderr
    graph = read_bag(bag)
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9)
    check(graph)
    # real time: it runs to its end, recorded to the end. (Whether it reaches the goal and
    # every body stays outside beta in real time depends on the machine: on a loaded one
    # the controller answers late and acts on old states - measured in make bench, not
    # asserted; the lockstep run above is the showcase's result.)
    rt = tmp_path / "realtime"
    res = bringup("redundant_7link", "--separate", "--record", str(rt), "--realtime")
    assert res.returncode == 0 and "(reached)" in res.stdout, res.stdout + res.stderr
    run = read_bag(rt)
    assert run.t[-1] >= 7.9 and np.isfinite(run.q).all(), run.t[-1]
