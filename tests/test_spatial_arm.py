"""The spatial arm model (arm_sim.spatial_arm, Pinocchio) checked against what does not
share its code: MuJoCo compiled from the same URDF (mass matrix, bias), finite differences
(Jacobians, Jdot qd), the energy's power balance; and the URDFs it must refuse."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from arm_sim.robot_files import RobotFileError, resolve
from arm_sim.spatial_arm import SpatialArm, UrdfChainError

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
ARMS = {
    "panda": dict(urdf=PANDA, end_effector="panda_hand_tcp"),
    "ur5": dict(urdf=UR5, end_effector="tool0"),
}

# a chain of every joint kind about skewed axes, with a fixed joint and offset inertias
ODD_CHAIN = """<robot name="odd">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 0.02 0.3" rpy="0.3 0.1 -0.2"/><mass value="2.0"/>
    <inertia ixx="0.05" ixy="0.001" ixz="-0.002" iyy="0.04" iyz="0.003" izz="0.03"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.0 0.2 0.05"/><mass value="1.2"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.02"/></inertial></link>
  <link name="b_fixed"><inertial><origin xyz="0.05 0 0"/><mass value="0.4"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="c"><inertial><origin xyz="0.0 0.0 0.1"/><mass value="0.8"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="continuous"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0.1 0 0.4" rpy="0.2 0 0"/><axis xyz="0.6 0.8 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/></joint>
  <joint name="jf" type="fixed"><parent link="b"/><child link="b_fixed"/><origin xyz="0 0.3 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="b_fixed"/><child link="c"/>
    <origin xyz="0 0.1 0"/><axis xyz="0 0.6 0.8"/><limit lower="-0.2" upper="0.3" effort="80" velocity="1"/></joint>
  <joint name="jt" type="fixed"><parent link="c"/><child link="tip"/><origin xyz="0 0 0.2"/></joint>
</robot>"""


def inertial_only(urdf_text: str) -> str:
    """The URDF without its geometry (MuJoCo needs no meshes for the dynamics)."""
    text = re.sub(r"<visual\b.*?</visual>", "", urdf_text, flags=re.S)
    return re.sub(r"<collision\b.*?</collision>", "", text, flags=re.S)


def _after_robot_tag(urdf_text: str) -> str:
    text = inertial_only(urdf_text)
    i = text.index(">", text.index("<robot")) + 1
    return (
        text[:i] + '<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>' + text[i:]
    )


def random_states(arm, rng, k=5):
    lo = np.where(np.isfinite(arm.lower), arm.lower, -math.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, math.pi)
    for _ in range(k):
        yield rng.uniform(lo, hi), rng.normal(size=arm.n)


def _write(tmp):
    path = tmp / "odd.urdf"
    path.write_text(ODD_CHAIN)
    return path


def mujoco_model(arm, kind):
    """MuJoCo's compilation of the arm's URDF: (model, data, the arm's dofs, their qpos
    addresses), the locked joints (the Panda's fingers) where the arm locked them."""
    text = ODD_CHAIN if kind == "odd" else resolve(ARMS[kind]["urdf"]).read_text()
    m = mujoco.MjModel.from_xml_string(_after_robot_tag(text))
    d = mujoco.MjData(m)
    dofs = [m.joint(name).dofadr[0] for name in arm.joint_names]
    qadr = [m.joint(name).qposadr[0] for name in arm.joint_names]
    for name, value in arm.locked.items():
        d.qpos[m.joint(name).qposadr[0]] = value
    return m, d, dofs, qadr


@pytest.mark.parametrize("kind", ["panda", "ur5", "odd"])
def test_mass_matrix_and_bias_agree_with_mujoco_from_the_same_urdf(kind, rng, tmp_path):
    arm = (
        SpatialArm(_write(tmp_path), end_effector="tip")
        if kind == "odd"
        else SpatialArm(**ARMS[kind])
    )
    m, d, dofs, qadr = mujoco_model(arm, kind)
    for q, qd in random_states(arm, rng):
        d.qpos[qadr], d.qvel[:] = q, 0.0
        d.qvel[dofs] = qd
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)  # (MuJoCo 4: from the data)
        np.testing.assert_allclose(arm.mass_matrix(q), M[np.ix_(dofs, dofs)], atol=1e-8)
        np.testing.assert_allclose(arm.bias_forces(q, qd), d.qfrc_bias[dofs], atol=1e-8)
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(arm.gravity_torques(q), d.qfrc_bias[dofs], atol=1e-8)


def _rotation_error(R1, R0):
    return pin.log3(R1 @ R0.T)  # world axes


@pytest.mark.parametrize("kind", ["panda", "ur5", "odd"])
def test_jacobian_and_jdot_qd_match_finite_differences(kind, rng, tmp_path):
    arm = (
        SpatialArm(_write(tmp_path), end_effector="tip")
        if kind == "odd"
        else SpatialArm(**ARMS[kind])
    )
    h = 1e-6
    for q, qd in random_states(arm, rng, 3):
        J = arm.jacobian(q)
        p0, R0 = arm.frame_pose(q)
        for j in range(arm.n):
            e = np.zeros(arm.n)
            e[j] = h
            pp, Rp = arm.frame_pose(q + e)
            pm, Rm = arm.frame_pose(q - e)
            np.testing.assert_allclose(J[:3, j], (pp - pm) / (2 * h), atol=1e-7)
            w = (_rotation_error(Rp, R0) - _rotation_error(Rm, R0)) / (2 * h)
            np.testing.assert_allclose(J[3:, j], w, atol=1e-7)
        # d/dt (J qd) along qdd = 0: the drift term
        fd = (arm.jacobian(q + h * qd) @ qd - arm.jacobian(q - h * qd) @ qd) / (2 * h)
        np.testing.assert_allclose(arm.jacobian_dot_qdot(q, qd), fd, atol=1e-6)
        t = arm.terms(q, qd)
        np.testing.assert_allclose(t.J, J, atol=1e-12)
        np.testing.assert_allclose(t.Xd, J @ qd, atol=1e-12)
        np.testing.assert_allclose(t.X[:3], p0, atol=1e-12)


@pytest.mark.parametrize("kind", ["panda", "ur5", "odd"])
def test_the_kinetic_energy_gradient_is_dT_dq_by_finite_differences(kind, rng, tmp_path):
    """dT/dq (the momentum observer's term) against central differences of
    T = 1/2 qd^T A(q) qd, A from MuJoCo's compilation of the same URDF (not Pinocchio)."""
    arm = (
        SpatialArm(_write(tmp_path), end_effector="tip")
        if kind == "odd"
        else SpatialArm(**ARMS[kind])
    )
    m, d, dofs, qadr = mujoco_model(arm, kind)
    h = 1e-6

    def T(q, qd):
        d.qpos[qadr] = q
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        return 0.5 * qd @ M[np.ix_(dofs, dofs)] @ qd

    for q, qd in random_states(arm, rng, 3):
        fd = np.array([(T(q + h * e, qd) - T(q - h * e, qd)) / (2 * h) for e in np.eye(arm.n)])
        np.testing.assert_allclose(arm.kinetic_energy_gradient(q, qd), fd, atol=1e-6)
        out = np.empty(arm.n)
        assert arm.kinetic_energy_gradient(q, qd, out) is out


@pytest.mark.parametrize("kind", ["panda", "odd"])
def test_the_energy_obeys_the_power_balance(kind, rng, tmp_path):
    """dE/dt = qd . tau along the forward dynamics (no friction): a wrong mass matrix,
    bias or gravity breaks it."""
    arm = (
        SpatialArm(_write(tmp_path), end_effector="tip")
        if kind == "odd"
        else SpatialArm(**ARMS[kind])
    )
    h = 1e-6
    for q, qd in random_states(arm, rng, 3):
        tau = rng.normal(size=arm.n) * 5.0
        qdd = arm.forward_dynamics(q, qd, tau)
        np.testing.assert_allclose(
            arm.mass_matrix(q) @ qdd + arm.bias_forces(q, qd), tau, atol=1e-9
        )

        def energy(s, q=q, qd=qd, qdd=qdd):
            qs, qds = q + s * qd + 0.5 * s * s * qdd, qd + s * qdd
            return arm.kinetic_energy(qs, qds) + arm.potential_energy(qs)

        power = (energy(h) - energy(-h)) / (2 * h)
        assert power == pytest.approx(qd @ tau, rel=1e-5, abs=1e-6)


def test_the_panda_locks_its_fingers_and_names_its_joints():
    arm = SpatialArm(**ARMS["panda"])
    assert arm.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert set(arm.locked) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert arm.n == 7 and arm.coordinates == ("x", "y", "z", "rx", "ry", "rz")
    np.testing.assert_allclose(arm.effort_limits, [87, 87, 87, 87, 12, 12, 12])
    assert arm.joint_positions(np.zeros(7)).shape == (8, 3)
    # the hand straight below the flange at q = 0, 0.107 + 0.1034 m further
    p, R = arm.frame_pose(np.zeros(7))
    np.testing.assert_allclose(p, [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107 - 0.1034], atol=1e-9)


BAD = {
    "floating": (
        '<joint name="j1" type="continuous">',
        '<joint name="j1" type="floating">',
        "floating base",
    ),
    "planar": (
        '<joint name="j2" type="revolute">',
        '<joint name="j2" type="planar">',
        "floating base",
    ),
    "two roots": ('<link name="tip"/>', '<link name="tip"/><link name="loose"/>', "one root link"),
    "undeclared link": (
        '<parent link="c"/><child link="tip"/>',
        '<parent link="elsewhere"/><child link="tip"/>',
        "not declared",
    ),
    "two parents": (
        '<joint name="jt" type="fixed"><parent link="c"/><child link="tip"/>',
        '<joint name="jt" type="fixed"><parent link="c"/><child link="b"/>',
        "closed loop",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_urdf_that_is_not_a_fixed_base_serial_arm_is_refused_with_the_reason(case, tmp_path):
    old, new, reason = BAD[case]
    assert old in ODD_CHAIN
    path = tmp_path / "bad.urdf"
    path.write_text(ODD_CHAIN.replace(old, new))
    with pytest.raises(UrdfChainError, match=reason):
        SpatialArm(path)


def test_names_that_are_not_there_or_not_a_chain_are_refused(tmp_path):
    path = _write(tmp_path)
    with pytest.raises(UrdfChainError, match=r"\['nope'\] are not movable joints"):
        SpatialArm(path, joints=["j1", "nope"])
    with pytest.raises(UrdfChainError, match="no frame 'hand'"):
        SpatialArm(path, end_effector="hand")
    with pytest.raises(UrdfChainError, match="not one chain from base to tip, in order"):
        SpatialArm(path, joints=["j2", "j1"])
    with pytest.raises(UrdfChainError, match="mimic"):
        SpatialArm(
            **ARMS["panda"]
            | {"joints": [*(f"panda_joint{i}" for i in range(1, 8)), "panda_finger_joint2"]}
        )
    with pytest.raises(RobotFileError, match="no prefix has share/no_such_robot"):
        SpatialArm("package://no_such_robot/robot.urdf")
    with pytest.raises(UrdfChainError, match="not a URDF"):
        (tmp_path / "x.urdf").write_text("<mujoco/>")
        SpatialArm(tmp_path / "x.urdf")


def test_the_torque_limits_default_to_the_urdfs_effort_limits():
    """torque_limits [] for a spatial arm: its URDF's efforts (the Panda's 87 and 12 N m);
    given ones win; a planar arm's [] stays unlimited."""
    from arm_sim.arm_params import torque_limits
    from arm_sim.model import PlanarArm

    panda = SpatialArm(**ARMS["panda"])
    np.testing.assert_array_equal(
        torque_limits({"torque_limits": []}, 7, panda), [87.0] * 4 + [12.0] * 3
    )
    np.testing.assert_array_equal(torque_limits({"torque_limits": [5.0] * 7}, 7, panda), 5.0)
    planar = PlanarArm([1.0] * 3, [1.0] * 3, [0.5] * 3, [0.1] * 3)
    assert torque_limits({"torque_limits": []}, 3, planar) is None
