"""The arm as URDF, checked by libraries that are not ours: yourdfpy (kinematics, axes,
masses, centres of mass) and Pinocchio (the mass matrix and the bias forces), on random
arms of 3, 4 and 7 links; a planar URDF read back as the arm, and what is refused."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest

from arm_sim.model import PlanarArm
from arm_sim.urdf import UrdfError, arm_urdf, planar_arm_from_urdf

from conftest import random_arm


def names(n):
    return [f"joint{i + 1}" for i in range(n)]


def load_yourdfpy(text):
    import yourdfpy

    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)


@pytest.mark.parametrize("n", [3, 4, 7])
def test_yourdfpy_sees_the_arm_the_model_is(n, rng):
    arm = random_arm(rng, n)
    robot = load_yourdfpy(arm_urdf(arm, names(n)))
    assert robot.actuated_joint_names == names(n)
    for j in robot.actuated_joint_names:
        np.testing.assert_array_equal(robot.joint_map[j].axis, [0.0, 0.0, 1.0])
    total = sum(link.inertial.mass for link in robot.robot.links if link.inertial is not None)
    assert total == pytest.approx(float(np.sum(arm.link_masses)), rel=1e-12)
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, n)
        robot.update_cfg(dict(zip(names(n), q)))
        T = robot.get_transform("end_effector", "world")
        theta, x, y = arm.forward_kinematics(q)
        np.testing.assert_allclose(T[:3, 3], [x, y, 0.0], atol=1e-12)
        np.testing.assert_allclose(math.atan2(T[1, 0], T[0, 0]), math.remainder(theta, 2 * math.pi), atol=1e-12)  # fmt: skip
        coms = arm.com_positions(q)
        for i in range(n):
            link = robot.link_map[f"link{i + 1}"]
            c = robot.get_transform(f"link{i + 1}", "world") @ link.inertial.origin[:, 3]
            np.testing.assert_allclose(c[:2], coms[i], atol=1e-12)


@pytest.mark.parametrize("n", [3, 4, 7])
def test_pinocchio_computes_the_models_mass_matrix_and_bias(n, rng):
    import pinocchio as pin

    arm = random_arm(rng, n)
    # revolute joints (with limits): Pinocchio's continuous joints are (cos, sin) pairs
    model = pin.buildModelFromXML(arm_urdf(arm, names(n), None, [-10.0] * n, [10.0] * n))
    model.gravity.linear = np.array([0.0, -arm.gravity, 0.0])  # the plane is x-y, gravity -y
    data = model.createData()
    assert model.nq == n
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, n)
        qd = rng.normal(size=n)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        np.testing.assert_allclose(M, arm.mass_matrix(q), atol=1e-10)
        b = pin.rnea(model, data, q, qd, np.zeros(n))
        np.testing.assert_allclose(b, arm.bias_forces(q, qd), atol=1e-9)


def test_a_generated_urdf_reads_back_as_the_same_arm(rng):
    arm = random_arm(rng, 5)
    lower, upper = -rng.uniform(0.5, 3.0, 5), rng.uniform(0.5, 3.0, 5)
    u = planar_arm_from_urdf(arm_urdf(arm, names(5), [10.0] * 5, lower, upper))
    back = PlanarArm(u.link_lengths, u.link_masses, u.com_fractions, u.link_inertias)
    for a, b in (
        (arm.link_lengths, back.link_lengths),
        (arm.link_masses, back.link_masses),
        (arm.com_fractions, back.com_fractions),
        (arm.link_inertias, back.link_inertias),
        (lower, u.lower),
        (upper, u.upper),
    ):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
    assert u.effort == [10.0] * 5 and u.joint_names == names(5)


ARM = PlanarArm([1.0, 0.8], [1.0, 2.0], [0.5, 0.5], [0.1, 0.1])


@pytest.mark.parametrize(
    ("edit", "reason"),
    [
        (
            lambda t: t.replace(
                'name="joint2" type="continuous"', 'name="joint2" type="prismatic"'
            ),
            "prismatic",
        ),
        (lambda t: t.replace('<axis xyz="0 0 1" />', '<axis xyz="0 1 0" />', 1), "not \\+z"),
        (
            lambda t: t.replace(
                '<origin xyz="0.5 0 0" rpy="0 0 0" />', '<origin xyz="0.5 0.1 0" rpy="0 0 0" />', 1
            ),
            "centre of mass",
        ),
        (
            lambda t: t.replace(
                "</robot>",
                '<joint name="extra" type="fixed"><parent link="link1"/><child link="tool"/></joint><link name="tool"/></robot>',
            ),
            "branches",
        ),
        (
            lambda t: t.replace(
                '<origin xyz="1.0 0 0" rpy="0 0 0" />', '<origin xyz="1.0 0 0" rpy="0.3 0 0" />', 1
            ),
            "rotate",
        ),
        (
            lambda t: t[: t.index("<inertial>")] + t[t.index("</inertial>") + len("</inertial>") :],
            "no inertial",
        ),
    ],
)
def test_a_urdf_that_is_not_a_planar_arm_is_refused_with_the_reason(edit, reason):
    text = arm_urdf(ARM, names(2))
    planar_arm_from_urdf(text)  # the unedited one is accepted
    with pytest.raises(UrdfError, match=reason):
        planar_arm_from_urdf(edit(text))


def test_arm_urdf_is_the_arm_of_every_node(tmp_path):
    """``arm.urdf`` under /**: the simulator, the controller and the trajectory all get the
    URDF's arm (its joint count too) and its joint limits."""
    from arm_sim.scenario import check_scenario, load_scenario

    arm = PlanarArm([0.9, 0.8, 0.7, 0.6], [1.0, 0.9, 0.8, 0.7], [0.5] * 4, [0.06, 0.05, 0.04, 0.03])
    path = tmp_path / "four.urdf"
    path.write_text(arm_urdf(arm, names(4), None, [-2.0] * 4, [2.0] * 4))
    from pathlib import Path

    scen = load_scenario(Path(__file__).parent / "fixtures" / "q3_operational_space.yaml")
    for section in ("simulator", "controller"):
        for k in [k for k in scen.sections[section] if k.startswith("arm.")]:
            del scen.sections[section][k]
    scen.common.update(
        {
            "arm.urdf": str(path),
            "friction.viscous": [0.0] * 4,
            "friction.coulomb": [0.0] * 4,
            "friction.static": [],
            "initial_positions": [0.3, 0.4, -0.2, 0.1],
            "torque_limits": [],
        }
    )
    for section in ("simulator", "controller"):
        scen.sections[section].pop("torque_limits", None)
        for k in [k for k in scen.sections[section] if k.startswith("friction.")]:
            del scen.sections[section][k]
    scen.sections["simulator"].pop("initial_positions", None)
    built = check_scenario(scen)
    for got in (built["simulator"].physics.arm, built["controller"].controller.arm):
        np.testing.assert_allclose(got.link_lengths, arm.link_lengths, atol=1e-12)
        np.testing.assert_allclose(got.link_inertias, arm.link_inertias, atol=1e-12)
    assert built["trajectory"].trajectory is not None
    bad = tmp_path / "bad.urdf"
    bad.write_text(arm_urdf(arm, names(4)).replace('type="continuous"', 'type="prismatic"', 1))
    scen.common["arm.urdf"] = str(bad)
    with pytest.raises(ValueError, match="arm.urdf: .*bad.urdf: joint 'joint1' is prismatic"):
        check_scenario(scen)
