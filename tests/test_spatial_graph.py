"""The Franka Panda and the UR5 through the same graph: ``bringup
config/scenarios/panda_reach.yaml`` (``ur5_reach.yaml``) runs the simulator, the
trajectory, the controller and the recorder on the URDF's arm in 3D; the recording is the
offline loop's run, state for state (lockstep, separate processes and composed, both
engines); /joint_states carry the URDF's joint names, /arm/ee_pose the hand's full pose,
/robot_description the URDF itself; the hand ends at its goal pose.

Every wait is bounded; each test run has its own ROS_DOMAIN_ID and stops only the
processes it started."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from arm_control.bagdata import read_bag
from arm_control.offline import run_scenario
from arm_sim.arm_params import arm_from_params
from arm_sim.scenario import load_scenario

from rosgraph import ROOT, ros2

pytestmark = pytest.mark.ros

SCENARIOS = ROOT / "config" / "scenarios"
PANDA = SCENARIOS / "panda_reach.yaml"
JOINTS = {
    "panda_reach": [f"panda_joint{i}" for i in range(1, 8)],
    "ur5_reach": [
        "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
        "wrist_1_joint", "wrist_2_joint", "wrist_3_joint",
    ],
}  # fmt: skip


def run(tmp_path, scenario, *args):
    bag = tmp_path / "bag"
    res = ros2("run", "arm_bringup", "bringup", str(scenario), "--quiet", "--record", str(bag),
               "--duration", "1.0", *args, timeout=300.0)  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "(reached)" in res.stdout + res.stderr
    return bag


@pytest.mark.parametrize(
    "name,engine,mode",
    [
        ("panda_reach", "native", "separate"),
        ("panda_reach", "mujoco", "composed"),
        ("ur5_reach", "mujoco", "separate"),
        ("ur5_reach", "native", "composed"),
    ],
)
def test_a_spatial_arm_through_the_graph_is_the_offline_loop(tmp_path, name, engine, mode):
    extra = tmp_path / "engine.yaml"
    extra.write_text(f"simulator:\n  ros__parameters:\n    engine: {engine}\n")
    path = SCENARIOS / f"{name}.yaml"
    bag = run(tmp_path, path, "--params", str(extra), f"--{mode}")
    graph = read_bag(bag)
    scen = load_scenario(path, extra)
    offline = run_scenario(scen, duration=1.0)
    assert graph.t.shape == offline.t.shape == (1001,)
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9)
    np.testing.assert_allclose(graph.tau[:-1], offline.tau[:-1], atol=1e-8)
    # the hand's pose as recorded is the model's forward kinematics of the recorded state
    arm = arm_from_params(scen.params("simulator"))
    held = np.isfinite(graph.ee[:, 0]).nonzero()[0]
    assert held.size > 900 and graph.ee.shape[1] == 6
    fk = np.array([arm.forward_kinematics(q) for q in graph.q[held]])
    np.testing.assert_allclose(graph.ee[held, :3], fk[:, :3], atol=1e-9)
    np.testing.assert_allclose(graph.ee[held, 3:], fk[:, 3:], atol=1e-9)
    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        _, _, raw = next(reader.messages(connections=[conns["/joint_states"]]))
        names = list(reader.deserialize(raw, conns["/joint_states"].msgtype).name)
        assert names == JOINTS[name]
        if "/robot_description" in conns:
            c = conns["/robot_description"]
            _, _, raw = next(reader.messages(connections=[c]))
            urdf = reader.deserialize(raw, c.msgtype).data
            assert urdf == arm.urdf_path.read_text()


def test_the_panda_reaches_its_goal_pose(tmp_path):
    """The whole path (3 s), lockstep: the hand within 1 mm and 0.1 degree of the goal
    the trajectory ends at."""
    bag = tmp_path / "bag"
    res = ros2("run", "arm_bringup", "bringup", str(PANDA), "--quiet", "--record", str(bag),
               timeout=300.0)  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    data = read_bag(bag)
    goal = np.array(load_scenario(PANDA).params("trajectory")["waypoints"][6:])
    arm = arm_from_params(load_scenario(PANDA).params("simulator"))
    X = arm.forward_kinematics(data.q[-1])
    assert np.linalg.norm(X[:3] - goal[:3]) < 1e-3, X
    from arm_control import so3

    turn = so3.log(so3.exp(goal[3:]) @ so3.exp(X[3:]).T)
    assert np.degrees(np.linalg.norm(turn)) < 0.1, turn


def test_the_panda_passes_the_post_and_the_box_through_the_graph(tmp_path):
    """config/scenarios/panda_obstacles.yaml (joint limits > obstacles > the hand's pose >
    posture) through the graph, lockstep, to its end: the run is the offline loop's, every
    link capsule keeps the safety distance, the hand ends within 1 cm of its goal, and
    /arm/markers draws the post, the box and the table with their safety distance."""
    from arm_control.metrics import compute_metrics

    path = SCENARIOS / "panda_obstacles.yaml"
    bag = tmp_path / "bag"
    res = ros2("run", "arm_bringup", "bringup", str(path), "--quiet", "--record", str(bag),
               timeout=600.0)  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    graph = read_bag(bag)
    scen = load_scenario(path)
    offline = run_scenario(scen)
    assert graph.t.shape == offline.t.shape
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9)
    m = compute_metrics(graph)["obstacles"]
    assert min(m["min_link_distance_m"]) >= m["safety_distance_m"], m
    goal = np.array(scen.params("trajectory")["waypoints"][-6:-3])
    arm = arm_from_params(scen.params("simulator"))
    assert np.linalg.norm(arm.forward_kinematics(graph.q[-1])[:3] - goal) < 0.01
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/arm/markers"]
        _, _, raw = next(reader.messages(connections=conns))
        msg = reader.deserialize(raw, conns[0].msgtype)
    shapes = {(str(mk.ns), int(mk.type)) for mk in msg.markers}
    # the post (a cylinder and its two end spheres), the box and the table (cubes), each
    # also grown by the safety distance
    for ns in ("obstacles", "safety_band"):
        assert {(ns, 3), (ns, 2), (ns, 1)} <= shapes, shapes  # CYLINDER, SPHERE, CUBE
