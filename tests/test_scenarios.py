"""The seed's four results, reproduced closed loop offline from the scenario files."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from arm_control.metrics import compute_metrics, obstacle_distances
from arm_control.offline import main as offline_main
from arm_control.offline import run_scenario
from arm_control.tasks.obstacle import parse_segments
from arm_sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "config" / "scenarios"


def scenario(name):
    return load_scenario(SCENARIOS / f"{name}.yaml")


@pytest.fixture(scope="module")
def runs():
    names = ["q2_joint_space", "q3_operational_space", "q4_task_hierarchy", "q5_obstacle_avoidance"]
    return {n: run_scenario(scenario(n)) for n in names}


def test_q2_tracks_the_joint_trajectories_with_a_friction_transient_only(runs):
    d = runs["q2_joint_space"]
    err = np.abs(d.task_errors["joint"]).max(axis=1)
    m = compute_metrics(d)["tasks"]["joint"]
    assert m["rms_error"] < 1e-2  # [rad]
    assert m["final_error"] < 1e-3
    assert d.t[err.argmax()] < 1.0  # the worst error is at the start of motion
    # the error is the friction's: without it the model is exact and tracking is perfect
    frictionless = copy.deepcopy(scenario("q2_joint_space"))
    for key in ("friction.viscous", "friction.coulomb", "friction.static"):
        frictionless["simulator"][key] = [0.0, 0.0, 0.0]
    d0 = run_scenario(frictionless)
    # what is left is the zero-order hold of the torque over each 1 ms period
    assert np.abs(d0.task_errors["joint"]).max() < min(1e-4, err.max() / 50)
    # the stiction peak shows in the torque at the start of motion (the seed's "dip")
    dtau = d.tau - d0.tau
    assert np.abs(dtau[: int(0.3 / 0.001)]).max() > 0.3


def test_q3_tracks_theta_x_y(runs):
    m = compute_metrics(runs["q3_operational_space"])
    assert m["tasks"]["operational"]["rms_error"] < 5e-3
    assert m["tasks"]["operational"]["final_error"] < 1e-3
    assert m["final_ee"]["x_m"] == pytest.approx(2.0, abs=1e-3)
    assert m["final_ee"]["y_m"] == pytest.approx(1.0, abs=1e-3)
    assert m["final_ee"]["theta_deg"] == pytest.approx(0.0, abs=0.1)


def test_q4_ends_at_90_degrees_with_the_joints_near_30_each(runs):
    d = runs["q4_task_hierarchy"]
    assert math.degrees(d.ee[-1, 0]) == pytest.approx(90.0, abs=0.2)
    np.testing.assert_allclose(np.degrees(d.q[-1]), 30.0, atol=2.0)
    assert np.abs(d.qd[-1]).max() < 1e-2  # and it has settled there


def test_q5_keeps_the_safety_distance_tracks_along_the_wall_and_reaches_the_goal(runs):
    d = runs["q5_obstacle_avoidance"]
    ctrl = d.params["controller"]
    segs = parse_segments(ctrl["obstacles.segments"])
    beta = ctrl["obstacles.safety_distance"]
    dist = obstacle_distances(d.ee[:, 1:], segs).min(axis=1)
    assert dist.min() > beta
    h = d.activation["obstacle"][:, 0]
    assert (h > 0.5).sum() > 100  # the repulsion really engaged
    active = h > 0.0
    # while held off the wall (closest point inside the segment, not at its end), the
    # end effector keeps moving parallel to it, along -x at a nearly constant height
    along = active & (d.ee[:, 1] > segs[0, 0])
    assert np.ptp(d.ee[along, 1]) > 0.2
    assert np.ptp(d.ee[along, 2]) < 0.05
    m = compute_metrics(d)
    assert m["tasks"]["operational"]["final_error"] < 5e-3
    assert np.all(np.abs(d.tau) <= np.array([150.0, 80.0, 40.0]))


def test_q5_without_the_obstacle_task_would_hit_the_wall():
    """The check above can fail: the same run without the repulsion enters the band."""
    scen = copy.deepcopy(scenario("q5_obstacle_avoidance"))
    scen["controller"]["task_stack"] = ["operational", "posture"]
    d = run_scenario(scen)
    segs = parse_segments(scen["controller"]["obstacles.segments"])
    assert (
        obstacle_distances(d.ee[:, 1:], segs).min()
        < scen["controller"]["obstacles.safety_distance"]
    )


def test_offline_command_line_prints_metrics(capsys):
    assert offline_main([str(SCENARIOS / "q4_task_hierarchy.yaml"), "--duration", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "orientation" in out and "posture" in out


def test_offline_command_line_rejects_a_bad_scenario(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    task_stack: [flying]\n")
    assert offline_main([str(bad)]) == 2
    assert "unknown task" in capsys.readouterr().err
    typo = tmp_path / "typo.yaml"
    typo.write_text("simulator:\n  ros__parameters:\n    control_perod: 0.001\n")
    assert offline_main([str(typo)]) == 2
    assert "control_perod" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("section", "key", "value", "reason"),
    [
        ("simulator", "control_perod", 0.001, "control_perod"),
        ("simulator", "initial_positions", [0.0, 0.0], "initial_positions"),
        ("simulator", "substeps", 0, "substeps"),
        ("simulator", "mode", "fast", "mode"),
        ("controller", "task_stack", ["joint", "joint"], "once"),
        ("controller", "tasks.joint.kp", -1.0, "tasks.joint.kp"),
        ("controller", "obstacles.segments", [0.0, 1.0, 2.0], "segments"),
        ("controller", "arm.link_lengths", [1.0, 1.0], "expected 2 values"),
        ("trajectory", "coordinates", ["joint1", "z"], "unknown"),
        ("trajectory", "waypoints", [0.0, 1.0, 2.0], "waypoints"),
        ("trajectory", "times", [0.0, 0.0], "times"),
        ("recorder", "topic", [], "recorder"),
        ("bringup", "duration", -1.0, "duration"),
    ],
)
def test_scenario_files_with_bad_fields_are_rejected_with_the_field(section, key, value, reason):
    from arm_control.offline import check_scenario

    scen = copy.deepcopy(scenario("q4_task_hierarchy"))
    scen[section][key] = value
    with pytest.raises(ValueError, match=reason):
        check_scenario(scen)


def test_every_shipped_scenario_is_valid():
    from arm_control.offline import check_scenario

    for path in SCENARIOS.glob("*.yaml"):
        check_scenario(path)
