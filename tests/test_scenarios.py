"""The assignment's four results, reproduced closed loop offline from the scenario files."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from arm_control.metrics import clearances, compute_metrics
from arm_control.offline import main as offline_main
from arm_control.offline import run_scenario
from arm_msgs_py.paramspec import ParamError
from arm_sim.scenario import Scenario, check_scenario, load_scenario
from arm_sim.world import Obstacles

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
        frictionless.sections["simulator"][key] = [0.0, 0.0, 0.0]
    d0 = run_scenario(frictionless)
    # what is left is the zero-order hold of the torque over each 1 ms period
    assert np.abs(d0.task_errors["joint"]).max() < min(1e-4, err.max() / 50)
    # the stiction peak shows in the torque at the start of motion (the assignment's "dip")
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
    world = Obstacles.from_params(d.params["simulator"])
    segs = world.segments
    dist, links = clearances(d, world)
    assert dist.min() > world.safety_distance
    assert links.min() > world.safety_distance
    h = d.activation["obstacle"][:, 0]  # the end effector's row against the wall
    assert (h == 1.0).sum() > 100  # the barrier really engaged
    active = h == 1.0
    # while held at the barrier (within 1 cm of beta + margin, the closest point inside
    # the segment), the end effector slides along the wall, -x at a nearly constant height
    d_b = world.safety_distance + d.params["controller"]["tasks.obstacle.margin"]
    along = active & (d.ee[:, 1] > segs[0, 0]) & (dist < d_b + 0.01)
    assert np.ptp(d.ee[along, 1]) > 0.15
    assert np.ptp(d.ee[along, 2]) < 0.015
    m = compute_metrics(d)
    assert m["tasks"]["operational"]["final_error"] < 5e-3


def test_q5_without_the_obstacle_task_would_hit_the_wall():
    """The check above can fail: the same run without the barrier enters the band."""
    scen = copy.deepcopy(scenario("q5_obstacle_avoidance"))
    scen.sections["controller"]["task_stack"] = ["operational", "posture"]
    d = run_scenario(scen)
    world = Obstacles.from_params(scen.common)
    assert world.distances(d.ee[:, 1:]).min() < world.safety_distance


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
        ("/**", "obstacles.segments", [0.0, 1.0, 2.0], "segments"),
        ("/**", "obstacles.safety_distance", -1.0, "safety_distance"),
        ("/**", "tasks.joint.kpp", 1.0, "belongs to no node; did you mean 'tasks.joint.kp'"),
        ("controller", "obstacles.segments", [0.0, 1.0, 2.0, 1.0], "world state"),
        ("simulator", "obstacles.safety_distance", 0.2, "under '/\\*\\*"),
        ("trajectory", "num_joints", 4, "disagree on the arm's number of joints"),
        ("trajectory", "arm.link_lengths", [1.0, 1.0, 0.5], "its arm puts the end effector"),
        ("planner", "speed", 1.0, "unknown section"),
        ("controller", "arm.link_lengths", [1.0, 1.0], r"arm.link_lengths has 2 entries"),
        ("trajectory", "coordinates", ["joint1", "z"], "unknown"),
        ("trajectory", "waypoints", [0.0, 1.0, 2.0], "waypoints"),
        ("trajectory", "times", [0.0, 0.0], "times"),
        ("recorder", "topic", [], "recorder"),
        ("bringup", "duration", -1.0, "duration"),
    ],
)
def test_scenario_files_with_bad_fields_are_rejected_with_the_field(section, key, value, reason):
    scen = copy.deepcopy(scenario("q4_task_hierarchy"))
    if section == "/**":
        scen.common[key] = value
    else:
        scen.sections.setdefault(section, {})[key] = value
    with pytest.raises(ParamError, match=reason):
        check_scenario(scen)


def test_every_problem_of_a_scenario_is_reported_at_once_with_the_fix():
    """Three mistakes in three sections: one run names all three, by full name, with the
    closest real name."""
    scen = copy.deepcopy(scenario("q4_task_hierarchy"))
    scen.sections["controller"]["tasks.posture.kdd"] = 3.0
    scen.sections["simulator"]["control_perod"] = 0.002
    scen.sections["trajectory"]["kind"] = "septic"
    with pytest.raises(ParamError) as err:
        check_scenario(scen)
    lines = str(err.value).splitlines()
    assert (
        "controller: unknown parameter 'tasks.posture.kdd'; did you mean 'tasks.posture.kd'?"
        in lines
    )
    assert "simulator: unknown parameter 'control_perod'; did you mean 'control_period'?" in lines
    assert any(line.startswith("trajectory: kind") for line in lines), lines


def test_friction_of_the_wrong_length_names_its_full_parameter():
    scen = copy.deepcopy(scenario("q4_task_hierarchy"))
    scen.common["friction.viscous"] = [0.1, 0.1]
    with pytest.raises(ParamError, match=r"needs 3 values .*: friction\.viscous has 2$"):
        check_scenario(scen)


def test_a_joint_count_change_lists_every_array_of_another_length_in_one_run():
    """Four link lengths and nothing else: one run names the source of the number (the
    link lengths) and every per-joint array that still has three values, defaults
    flagged, in each node's terms; a bad value elsewhere is reported in the same run."""
    scen = copy.deepcopy(scenario("q4_task_hierarchy"))
    scen.common["arm.link_lengths"] = [1.0, 1.0, 1.0, 0.5]
    scen.sections["controller"]["tasks.posture.target"] = [0.1, 0.2]
    scen.sections["controller"]["tasks.joint.kp"] = -1.0
    with pytest.raises(ParamError) as err:
        check_scenario(scen)
    lines = str(err.value).splitlines()
    sim = next(line for line in lines if line.startswith("simulator: the arm has 4 joints"))
    assert "(arm.link_lengths has 4 entries)" in sim
    for field in ("arm.link_masses", "arm.com_fractions", "arm.link_inertias",
                  "friction.viscous", "friction.coulomb", "initial_positions"):  # fmt: skip
        assert f"{field} has 3" in sim, (field, sim)
    assert "torque_limits" not in sim or "torque_limits has 3" in sim
    ctl = next(line for line in lines if line.startswith("controller: the arm has 4 joints"))
    assert "tasks.posture.target has 2" in ctl and "arm.link_masses has 3" in ctl
    assert any(line.startswith("controller: tasks.joint.kp: must be >=") for line in lines)
    # fixed as the line says, every node agrees
    four = {"arm.link_masses": [1.0] * 4, "arm.com_fractions": [0.5] * 4,
            "arm.link_inertias": [0.08] * 4, "initial_positions": [0.1] * 4}  # fmt: skip
    for name in ("friction.viscous", "friction.coulomb", "friction.static", "torque_limits"):
        if scen.common.get(name):
            four[name] = [scen.common[name][0]] * 4
    scen.common.update(four)
    scen.sections["controller"]["tasks.posture.target"] = []
    scen.sections["controller"]["tasks.joint.kp"] = 10.0
    built = check_scenario(scen)
    assert built["simulator"].physics.arm.n == built["controller"].controller.arm.n == 4


def test_a_default_of_another_length_is_said_to_be_the_default():
    scen = Scenario()
    scen.common["arm.link_lengths"] = [1.0, 1.0]
    with pytest.raises(ParamError, match=r"arm\.link_masses has 3 \(its default\)"):
        check_scenario(scen)


def test_a_four_link_variant_of_an_assignment_scenario_is_one_block_changed(tmp_path):
    """The arm is declared once, under /**: the 4-link Q3 changes that block only (the
    arm, its friction, limits and start), and every node follows, the trajectory's joint
    count included; the end effector still reaches its goal."""
    import yaml

    doc = yaml.safe_load((SCENARIOS / "q3_operational_space.yaml").read_text())
    common = doc["/**"]["ros__parameters"]
    common["arm"] = {
        "link_lengths": [0.8, 0.8, 0.7, 0.7],
        "link_masses": [1.0, 0.8, 0.6, 0.4],
        "com_fractions": [0.5, 0.5, 0.5, 0.5],
        "link_inertias": [0.05, 0.04, 0.025, 0.016],
        "gravity": 9.81,
    }
    common["friction"] = {**common["friction"], "viscous": [0.2, 0.1, 0.05, 0.05],
                          "coulomb": [0.3, 0.2, 0.1, 0.1], "static": [0.6, 0.4, 0.2, 0.2]}  # fmt: skip
    common["torque_limits"] = [150.0, 80.0, 40.0, 20.0]
    common["initial_positions"] = [0.5, 0.6, -0.4, -0.3]
    changed = [
        k
        for k in doc
        if doc[k] != yaml.safe_load((SCENARIOS / "q3_operational_space.yaml").read_text())[k]
    ]
    assert changed == ["/**"]
    scen = Scenario.from_document(doc)
    built = check_scenario(scen)
    assert built["simulator"].physics.arm.n == built["controller"].controller.arm.n == 4
    run = run_scenario(scen)
    assert run.q.shape[1] == 4
    # theta, x, y at the end of Q3's cubic, within 1 cm and 1 deg: the fourth joint's
    # self-motion is not regulated (Q3's stack has no posture level) and meets the friction
    goal = np.array([0.0, 2.0, 1.0])
    assert np.abs(run.ee[-1] - goal).max() < 2e-2, run.ee[-1]
    # the offset is the plant's friction, which the model does not know (docs/scenarios.md):
    # it never settles; with the disturbance observer the same arm settles to 1e-4
    off = compute_metrics(run)["tasks"]["operational"]
    assert off["settle_time_s"] is None and off["final_error"] > 1e-3, off
    on = compute_metrics(
        run_scenario(
            SCENARIOS / "q3_operational_space.yaml", params=[_four(tmp_path, doc), OBSERVER]
        )
    )["tasks"]["operational"]
    assert on["settle_time_s"] is not None and on["final_error"] < 1e-4, on


OBSERVER = SCENARIOS.parent / "observer_on.yaml"


def _four(tmp_path, doc) -> Path:
    """The four-link block as an overlay file, as a user would write it."""
    import yaml

    path = tmp_path / "four_links.yaml"
    path.write_text(yaml.safe_dump({"/**": doc["/**"]}))
    return path


def test_every_shipped_scenario_is_valid():
    paths = sorted(SCENARIOS.glob("*.yaml"))
    assert [p.stem for p in paths] == [
        "panda_obstacles",
        "panda_reach",
        "q2_joint_space",
        "q3_operational_space",
        "q4_task_hierarchy",
        "q5_obstacle_avoidance",
        "redundant_7link",
        "ur5_reach",
    ]
    for path in paths:
        built = check_scenario(load_scenario(path), required=("simulator", "controller"))
        n = {"redundant_7link": 7, "panda_reach": 7, "panda_obstacles": 7, "ur5_reach": 6}.get(
            path.stem, 3
        )
        assert built["simulator"].physics.arm.n == built["controller"].controller.arm.n == n


def test_obstacles_are_declared_once_and_reach_every_node_that_reads_them():
    scen = scenario("q5_obstacle_avoidance")
    assert "obstacles.segments" in scen.common
    assert not any("obstacles.segments" in v for v in scen.sections.values())
    built = check_scenario(scen)
    sim_world = built["simulator"].obstacles
    ctrl_world = built["controller"].controller.world
    np.testing.assert_array_equal(sim_world.segments, [[1.45, 1.25, 2.8, 1.25]])
    np.testing.assert_array_equal(ctrl_world.segments, sim_world.segments)
    assert ctrl_world.safety_distance == sim_world.safety_distance == 0.1


def test_a_scenario_in_the_old_form_gets_an_error_naming_the_new_place(tmp_path):
    import yaml

    doc = yaml.safe_load((SCENARIOS / "q5_obstacle_avoidance.yaml").read_text())
    # the previous version declared the obstacles in the controller's section
    doc["controller"]["ros__parameters"]["obstacles"] = doc["/**"]["ros__parameters"].pop(
        "obstacles"
    )
    old = tmp_path / "old_q5.yaml"
    old.write_text(yaml.safe_dump(doc))
    with pytest.raises(ParamError) as err:
        check_scenario(load_scenario(old))
    text = str(err.value)
    assert "controller: ['obstacles.safety_distance', 'obstacles.segments'] are world state" in text
    assert "'/**: ros__parameters: obstacles: ...'" in text
    assert offline_main([str(old)]) == 2


def test_validation_needs_every_node_it_runs_registered_and_never_skips():
    """bringup asks for the nodes it starts: one that is not registered is an error."""
    from arm_sim.registry import node_class, node_package

    with pytest.raises(
        ParamError, match=r"no parameter table registered for node\(s\) \['planner'\]"
    ):
        check_scenario(scenario("q5_obstacle_avoidance"), required=("controller", "planner"))
    assert node_package("controller") == "arm_control"
    assert node_package("simulator") == "arm_sim"
    with pytest.raises(ParamError, match="no node 'planner' registered"):
        node_class("planner")
