"""Obstacles in 3D for a spatial arm's whole body: the world's solids, the link capsules
fitted to the URDF's collision meshes, the barrier rows (their clearance against an
independent computation, their Jacobian and J-dot qd against finite differences), the
barrier holding closed loop, and the showcase scenario."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from test_spatial_arm import ARMS

from arm_control.state import ControlState
from arm_control.tasks.spatial_obstacle import SpatialObstacleTask
from arm_msgs_py.paramspec import ParamError
from arm_sim.link_capsules import collision_points, fit_capsule, read_stl
from arm_sim.spatial_arm import SpatialArm
from arm_sim.world import Obstacles

from rosgraph import ROOT

Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
SCENARIO = ROOT / "config" / "scenarios" / "panda_obstacles.yaml"
# obstacles all around the Panda's reach, so that random states bring every kind of
# closest feature (a sphere's centre, a bar's axis and its ends, a box's faces, edges and
# corners, the floor) near some link
WORLD = {
    "obstacles.spheres": [0.5, 0.2, 0.5, 0.05, -0.3, -0.3, 0.6, 0.08],
    "obstacles.capsules": [
        0.45,
        -0.3,
        0.0,
        0.45,
        -0.3,
        0.8,
        0.04,
        -0.4,
        0.3,
        0.5,
        0.2,
        0.5,
        0.3,
        0.03,
    ],
    "obstacles.boxes": [0.6, 0.0, 0.1, 0.2, 0.3, 0.2, 0.0, 0.5, 0.4, 0.3, 0.1, 0.15],
    "obstacles.floor": True,
    "obstacles.floor_z": -0.05,
}


@pytest.fixture(scope="module", params=["panda", "ur5"])
def arm(request):
    return SpatialArm(**ARMS[request.param])


def _rows(task, arm, q, qd):
    return task.evaluate(ControlState.compute(arm, 0.0, q, qd), task.fixed_reference)


def test_the_world_takes_solids_and_refuses_what_is_wrong():
    w = Obstacles.from_params(WORLD)
    assert len(w) == w.solids == 7
    assert w.solid_names() == (
        "sphere1",
        "sphere2",
        "capsule1",
        "capsule2",
        "box1",
        "box2",
        "floor",
    )
    for bad, why in [
        ({"obstacles.spheres": [0, 0, 0]}, "4 numbers per shape"),
        ({"obstacles.spheres": [0, 0, 0, -1]}, "radius must be > 0"),
        ({"obstacles.boxes": [0, 0, 0, 1, 0, 1]}, "sizes must be > 0"),
        ({"obstacles.capsules": [0, 0, 0, 1, 1, 1, float("nan")]}, "finite"),
        ({"obstacles.capsules": [1, 1, 1, 1, 1, 1, 0.1]}, "declare a sphere"),
        (
            {"obstacles.segments": [0, 0, 1, 1], "obstacles.floor": True},
            "declare the ones of your arm",
        ),
    ]:
        with pytest.raises(ParamError, match=why):
            Obstacles.from_params(bad)
    with pytest.raises(ParamError, match="is planar"):
        w.check_arm(False, "the planar arm")
    with pytest.raises(ParamError, match="is spatial"):
        Obstacles.from_params({"obstacles.segments": [0, 0, 1, 1]}).check_arm(True, "the Panda")


def test_the_reference_clearances_are_those_of_the_geometry():
    """The independent clearances (a golden-section search) of a hand-made layout: an
    axis along y at x 0.5, z 0.5 (radius 0.01)."""
    w = Obstacles.from_params(
        {
            "obstacles.spheres": [0.5, 0.0, 0.8, 0.05],  # 0.3 above the axis
            "obstacles.capsules": [0.45, -0.3, 0.0, 0.45, -0.3, 0.8, 0.04],  # 0.05 beside it
            "obstacles.boxes": [0.9, 0.0, 0.1, 0.2, 0.3, 0.2],  # its top edge x 0.8, z 0.2
            "obstacles.floor": True,
            "obstacles.floor_z": -0.05,
        }
    )
    a = np.array([[[0.5, 0.5, 0.5]]])
    b = np.array([[[0.5, -0.5, 0.5]]])
    d = w.capsule_distances(a, b, [0.01])[0, 0]
    np.testing.assert_allclose(
        d, [0.3 - 0.06, 0.05 - 0.05, np.hypot(0.3, 0.3) - 0.01, 0.54], atol=1e-9
    )


def test_a_fitted_capsule_holds_its_geometry_tightly(tmp_path):
    """A cylinder (sampled) gives back its own capsule; every mesh point of the Panda's
    links is inside its link's capsule; binary and ASCII STL read alike."""
    ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = np.stack([0.05 * np.cos(ang), 0.05 * np.sin(ang), np.zeros(64)], axis=1)
    cyl = np.vstack([ring + [0, 0, z] for z in np.linspace(-0.2, 0.2, 9)])
    cap = fit_capsule(cyl)
    assert cap.radius == pytest.approx(0.05, rel=1e-6)
    assert sorted([cap.a[2], cap.b[2]]) == pytest.approx([-0.2, 0.2], abs=1e-9)
    for pts in collision_points(ARMS["panda"]["urdf"]).values():
        c = fit_capsule(pts)
        u = c.b - c.a
        t = np.clip((pts - c.a) @ u / max(u @ u, 1e-30), 0.0, 1.0)
        assert np.linalg.norm(pts - (c.a + t[:, None] * u), axis=1).max() <= c.radius + 1e-9
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0.5]])
    binary = tmp_path / "t.stl"
    binary.write_bytes(
        b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, *tri.ravel(), 0)
    )
    ascii_ = tmp_path / "a.stl"
    ascii_.write_text("solid t\nfacet normal 0 0 1\nouter loop\n"
                      + "".join(f"vertex {x} {y} {z}\n" for x, y, z in tri)
                      + "endloop\nendfacet\nendsolid t\n")  # fmt: skip
    np.testing.assert_allclose(read_stl(binary), tri, atol=1e-7)
    np.testing.assert_allclose(read_stl(ascii_), tri)


def test_every_link_capsule_is_carried_by_its_joint(arm):
    names, joint, a, b, radius = arm.link_capsules
    assert len(names) >= arm.n - 1 and np.all(radius > 0.0) and np.all(joint < arm.n)
    # a capsule moves with its joint: fixed in that joint's frame (its distance to the
    # joint's origin does not change with q)
    rng = np.random.default_rng(0)
    d0 = None
    for _ in range(3):
        q = rng.uniform(-1.0, 1.0, arm.n)
        wa, wb = arm.capsule_segments(q)
        origins = arm.joint_positions(q)[joint]
        d = np.linalg.norm(wa - origins, axis=1), np.linalg.norm(wb - origins, axis=1)
        if d0 is not None:
            np.testing.assert_allclose(d, d0, atol=1e-12)
        d0 = d


def test_the_barrier_rows_match_the_geometry_and_finite_differences(arm):
    """At random states: each row's clearance is the independent one (outside the
    solids), ``J_d`` the
    derivative of the clearance, ``J-dot qd`` the derivative of ``J_d qd`` along the
    motion (central differences, h = 1e-6)."""
    world = Obstacles.from_params(WORLD)
    task = SpatialObstacleTask(100.0, 20.0, world, arm, 0.02)
    assert len(task.coordinates) == len(arm.link_capsules[0]) * world.solids
    rng = np.random.default_rng(7)
    start = Q0 if arm.n == 7 else np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    h = 1e-6
    worst_J = worst_D = worst_v = 0.0
    for _ in range(40):
        q = start + rng.normal(0.0, 0.6, arm.n)
        qd = rng.normal(0.0, 1.0, arm.n)
        T = _rows(task, arm, q, qd)
        d = task.barrier_distance - T.error
        a, b = arm.capsule_segments(q)
        ref = world.capsule_distances(a[None], b[None], arm.link_capsules[4])[0].ravel()
        # where an axis runs inside a box the reference (an unsigned distance) says 0
        # there, the rows the depth of the point they push out: negative, and no larger
        inside = ref <= -arm.link_capsules[4].repeat(world.solids) + 1e-12
        assert np.all(d[inside] <= ref[inside] + 1e-12)
        worst_v = max(worst_v, float(np.abs(d - ref)[~inside].max()))
        dq = rng.normal(0.0, 1.0, arm.n)
        dp = task.barrier_distance - _rows(task, arm, q + h * dq, qd).error
        dm = task.barrier_distance - _rows(task, arm, q - h * dq, qd).error
        out = ~inside  # inside a box the depth is not smooth where two faces tie
        worst_J = max(worst_J, float(np.abs((dp - dm) / (2 * h) - T.J @ dq)[out].max()))
        vp = _rows(task, arm, q + h * qd, qd).J @ qd
        vm = _rows(task, arm, q - h * qd, qd).J @ qd
        worst_D = max(worst_D, float(np.abs((vp - vm) / (2 * h) - T.Jdot_qd)[out].max()))
    assert worst_v < 1e-9
    assert worst_J < 1e-7
    assert worst_D < 1e-6


def test_each_feature_of_a_box_and_a_bar_gives_the_right_drift():
    """One link capsule placed by hand against a box's face, edge and corner and a bar's
    axis and end: the closed-form J-dot qd against finite differences, feature by
    feature (the random states of the test above may miss one)."""
    arm = SpatialArm(**ARMS["panda"])
    names, joint, *_ = arm.link_capsules
    hand = names.index("panda_hand")
    a, b = arm.capsule_segments(Q0)
    c = 0.5 * (a[hand] + b[hand])
    cases = {
        "face": {"obstacles.boxes": [*(c + [0, 0, -0.2]), 0.5, 0.5, 0.2]},
        "edge": {"obstacles.boxes": [*(c + [0.2, 0, -0.2]), 0.2, 0.6, 0.2]},
        "corner": {"obstacles.boxes": [*(c + [0.2, 0.25, -0.2]), 0.2, 0.2, 0.2]},
        "bar axis": {
            "obstacles.capsules": [*(c + [0.15, -0.5, 0.02]), *(c + [0.15, 0.5, -0.02]), 0.02]
        },
        "bar end": {"obstacles.capsules": [*(c + [0.15, 0.0, 0.0]), *(c + [0.5, 0.0, 0.0]), 0.02]},
        "sphere": {"obstacles.spheres": [*(c + [0.0, 0.05, -0.2]), 0.05]},
    }
    rng = np.random.default_rng(3)
    h = 1e-6
    for what, world in cases.items():
        task = SpatialObstacleTask(100.0, 20.0, Obstacles.from_params(world), arm, 0.0)
        row = task.coordinates.index(f"panda_hand_{Obstacles.from_params(world).solid_names()[0]}")
        for _ in range(5):
            q = Q0 + rng.normal(0.0, 0.05, 7)
            qd = rng.normal(0.0, 1.0, 7)
            T = _rows(task, arm, q, qd)
            vp = _rows(task, arm, q + h * qd, qd).J[row] @ qd
            vm = _rows(task, arm, q - h * qd, qd).J[row] @ qd
            assert abs((vp - vm) / (2 * h) - T.Jdot_qd[row]) < 1e-6, what


def test_the_obstacle_task_refuses_a_world_it_cannot_keep():
    arm = SpatialArm(**ARMS["panda"])
    with pytest.raises(ParamError, match="needs obstacles"):
        SpatialObstacleTask(100.0, 20.0, Obstacles.from_params({}), arm, 0.0)
    with pytest.raises(ParamError, match="is spatial"):
        SpatialObstacleTask(
            100.0, 20.0, Obstacles.from_params({"obstacles.segments": [0, 0, 1, 1]}), arm, 0.0
        )


@pytest.mark.parametrize("duration", [0.6, 1.0, 1.6, 2.4])
def test_the_barrier_holds_from_rest_at_four_speeds(duration):
    """The hand is driven straight down through a box (the setpoint ends 5 cm inside
    it) at four speeds, from rest: no link comes closer than the safety distance, and
    the hand stops above the box."""
    from arm_control.metrics import clearances
    from arm_control.offline import run_scenario
    from arm_sim.scenario import Scenario, load_scenario

    base = load_scenario(SCENARIO)
    arm = SpatialArm(**ARMS["panda"])
    p, _ = arm.frame_pose(Q0)
    top = 0.20
    traj = {
        "times": [0.0, duration],
        "waypoints": [
            *p,
            -3.136854,
            0.022902,
            -0.156974,
            p[0],
            p[1],
            top - 0.05,
            -3.136854,
            0.022902,
            -0.156974,
        ],  # fmt: skip
    }
    world = {
        "capsules": [],
        "boxes": [p[0], p[1], top / 2, 0.3, 0.3, top],
        "floor": True,
        "floor_z": 0.0,
        "safety_distance": 0.04,
    }
    scen = base.merged(
        Scenario.from_document(
            {
                "/**": {"ros__parameters": {"obstacles": world}},
                "trajectory": {"ros__parameters": traj},
            }
        )  # fmt: skip
    )
    data = run_scenario(scen, duration=duration + 0.8)
    _, links = clearances(data, Obstacles.from_params(scen.params("simulator")))
    assert links.min() >= 0.04, links.min()
    assert links.min() < 0.06  # and it did come close: the barrier held it
    assert abs(float(data.qd[-1] @ data.qd[-1])) < 0.05  # stopped


def test_the_showcase_keeps_every_link_clear_and_reaches_its_goal():
    """config/scenarios/panda_obstacles.yaml offline: joint limits, obstacles, the hand's
    pose, the posture; every link capsule keeps the safety distance from the post, the
    box and the table, and the hand ends within 1 cm of its goal."""
    from arm_control.metrics import compute_metrics
    from arm_control.offline import run_scenario
    from arm_sim.scenario import load_scenario

    scen = load_scenario(SCENARIO)
    data = run_scenario(scen)
    m = compute_metrics(data)
    beta = m["obstacles"]["safety_distance_m"]
    assert min(m["obstacles"]["min_link_distance_m"]) >= beta
    assert not m["obstacles"]["inside_safety_distance"]
    goal = np.array(scen.params("trajectory")["waypoints"][-6:-3])
    assert np.linalg.norm(data.ee[-1, :3] - goal) < 0.01
    # the barrier mattered: without it a link comes closer than the safety distance
    stack = {
        "controller": {
            "ros__parameters": {"task_stack": ["joint_limits", "operational", "posture"]}
        }
    }
    from arm_sim.scenario import Scenario

    free = run_scenario(scen.merged(Scenario.from_document(stack)))
    assert min(compute_metrics(free)["obstacles"]["min_link_distance_m"]) < beta


def test_the_mujoco_engine_collides_the_links_with_the_solids():
    """The Panda, limp (no torque), falls onto a table 0.3 m up: MuJoCo's contacts hold its
    collision meshes on the table top; the native engine (no contacts) lets it through."""
    from arm_sim.spatial_mujoco import SpatialMujocoPhysics
    from arm_sim.spatial_physics import SpatialPhysics

    arm = SpatialArm(**ARMS["panda"])
    world = Obstacles.from_params({"obstacles.floor": True, "obstacles.floor_z": 0.3})
    lowest = {}
    for name, plant in (
        ("mujoco", SpatialMujocoPhysics(arm, dt=1e-3, substeps=2, obstacles=world)),
        ("native", SpatialPhysics(arm, dt=1e-3, substeps=2)),
    ):
        plant.reset(Q0)
        low = np.inf
        for _ in range(800):
            plant.advance(np.zeros(7))
            low = min(low, float(arm.frame_pose(plant.q)[0][2]))
        lowest[name] = low
        if name == "mujoco":
            assert plant.data.ncon > 0  # resting on the table
    assert lowest["mujoco"] > 0.3 - 0.01, lowest  # the fingers' meshes stop at the top
    assert lowest["native"] < 0.2, lowest


def test_the_solids_are_drawn_where_they_are_with_their_safety_distance():
    """/arm/markers of a spatial world: a sphere, a capsule (a cylinder along its axis
    and two end spheres), a box and the table, each again grown by beta (translucent)."""
    from visualization_msgs.msg import Marker

    from arm_msgs_py.convert import MarkersFiller

    w = Obstacles.from_params(
        {
            "obstacles.spheres": [0.5, 0.0, 0.8, 0.05],
            "obstacles.capsules": [0.3, 0.3, 0.0, 0.3, 0.6, 0.4, 0.03],
            "obstacles.boxes": [0.6, 0.0, 0.1, 0.2, 0.3, 0.2],
            "obstacles.floor": True,
            "obstacles.safety_distance": 0.04,
        }
    )
    msg = MarkersFiller(solids=w.primitives()).fill(0, np.zeros((2, 3)))
    drawn = [m for m in msg.markers if m.ns in ("obstacles", "safety_band")]
    assert len(drawn) == 2 * (1 + 3 + 1 + 1)
    cyl = next(m for m in drawn if m.type == Marker.CYLINDER and m.ns == "obstacles")
    axis = np.array([0.0, 0.3, 0.4]) / 0.5
    o = cyl.pose.orientation
    import pinocchio as pin

    R = pin.Quaternion(o.w, o.x, o.y, o.z).toRotationMatrix()
    np.testing.assert_allclose(R[:, 2], axis, atol=1e-12)  # the cylinder's z is the axis
    assert cyl.scale.z == pytest.approx(0.5) and cyl.scale.x == pytest.approx(0.06)
    band = next(m for m in drawn if m.type == Marker.SPHERE and m.ns == "safety_band"
                and m.pose.position.z == pytest.approx(0.8))  # fmt: skip
    assert band.scale.x == pytest.approx(2 * (0.05 + 0.04)) and band.color.a < 0.5
    box = next(m for m in drawn if m.type == Marker.CUBE and m.ns == "obstacles"
               and m.pose.position.x == pytest.approx(0.6))  # fmt: skip
    assert (box.scale.x, box.scale.y, box.scale.z) == pytest.approx((0.2, 0.3, 0.2))
