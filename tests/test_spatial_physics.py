"""The native engine of a spatial arm (arm_sim.spatial_physics): energy conserved with no
torque and no friction, the power balance with them, MuJoCo's own RK4 of the same URDF
followed to 1e-6 rad over 2 s, hard stops that never add energy, no non-finite torque."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from test_spatial_arm import ARMS, _after_robot_tag

from arm_sim.mujoco_engine import LIMIT_TOLERANCE
from arm_sim.physics import Friction
from arm_sim.robot_files import resolve
from arm_sim.spatial_arm import SpatialArm
from arm_sim.spatial_physics import SpatialPhysics

Q0 = np.array([0.1, -0.4, 0.2, -2.0, 0.3, 1.7, 0.6])


@pytest.fixture(scope="module")
def panda():
    return SpatialArm(**ARMS["panda"])


def test_energy_is_conserved_with_no_torque_and_no_friction(panda):
    ph = SpatialPhysics(panda, dt=1e-3, substeps=2)
    ph.reset(Q0, np.full(7, 0.5))
    e0 = ph.energy()
    for _ in range(1000):
        ph.advance(np.zeros(7))
    assert abs(ph.energy() - e0) < 1e-6 * max(1.0, abs(e0))
    assert np.max(np.abs(ph.q - Q0)) > 0.1  # it moved (it fell)


def test_the_power_balance_holds_with_torque_and_friction(panda):
    fr = Friction.create(7, viscous=[0.5] * 7, coulomb=[0.2] * 7, static=[0.3] * 7)
    ph = SpatialPhysics(panda, fr, dt=1e-3, substeps=4)
    ph.reset(Q0, np.full(7, 0.3))
    tau = np.array([2.0, -1.0, 1.0, 0.5, -0.3, 0.2, 0.1])
    e0, work, loss = ph.energy(), 0.0, 0.0
    p_prev = ph.qd @ tau, ph.qd @ ph.state().tau_friction
    for _ in range(500):
        ph.advance(tau)
        p = ph.qd @ tau, ph.qd @ ph.state().tau_friction
        work += 0.5 * (p[0] + p_prev[0]) * ph.dt
        loss += 0.5 * (p[1] + p_prev[1]) * ph.dt
        p_prev = p
    assert loss > 0.0  # friction dissipates
    assert ph.energy() - e0 == pytest.approx(work - loss, rel=1e-3, abs=1e-4)


def test_the_native_engine_follows_mujocos_rk4_of_the_same_urdf(panda):
    """Contacts off (no geometry), the same step and the same held torque: 2 s agree."""
    dt, substeps = 1e-3, 2
    text = resolve(ARMS["panda"]["urdf"]).read_text()
    for name in panda.locked:  # the fingers welded where the model locks them (at 0)
        assert panda.locked[name] == 0.0
        text = text.replace(
            f'<joint name="{name}" type="prismatic"', f'<joint name="{name}" type="fixed"'
        )
    m = mujoco.MjModel.from_xml_string(_after_robot_tag(text))
    m.opt.timestep = dt / substeps
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    # the plant of the test: no joint limits, damping, friction loss or armature
    m.jnt_limited[:] = 0
    m.dof_damping[:] = m.dof_frictionloss[:] = m.dof_armature[:] = 0.0
    assert m.nv == 7
    d = mujoco.MjData(m)
    qadr = [m.joint(n).qposadr[0] for n in panda.joint_names]
    dofs = [m.joint(n).dofadr[0] for n in panda.joint_names]
    ph = SpatialPhysics(panda, dt=dt, substeps=substeps)
    qd0 = np.array([0.2, -0.1, 0.3, 0.1, -0.2, 0.4, 0.1])
    ph.reset(Q0, qd0)
    d.qpos[qadr], d.qvel[dofs] = Q0, qd0
    tau = np.array([1.0, 2.0, -1.0, 0.5, 0.2, -0.1, 0.05])
    worst = 0.0
    for _ in range(2000):
        ph.advance(tau)
        d.qfrc_applied[dofs] = tau
        for _ in range(substeps):
            mujoco.mj_step(m, d)
        worst = max(worst, float(np.max(np.abs(ph.q - d.qpos[qadr]))))
    assert worst < 1e-6, worst


def test_a_hard_stop_never_adds_energy_and_keeps_the_joint_inside(panda):
    ph = SpatialPhysics(panda, dt=1e-3, substeps=2, joint_limits=(panda.lower, panda.upper))
    q = Q0.copy()
    q[3] = panda.upper[3] - 0.01
    qd = np.zeros(7)
    qd[3] = 3.0  # into the stop
    ph.reset(q, qd)
    e = ph.energy()
    for _ in range(200):
        ph.advance(np.zeros(7))
        assert np.all(ph.q <= panda.upper + 1e-12) and np.all(ph.q >= panda.lower - 1e-12)
        assert ph.energy() <= e + 1e-9
        e = ph.energy()


def test_a_non_finite_torque_is_refused_and_the_state_kept(panda):
    ph = SpatialPhysics(panda, dt=1e-3, substeps=2)
    ph.reset(Q0)
    before = ph.state()
    for bad in ([np.nan] * 7, [1.0] * 6, [np.inf, *[0.0] * 6]):
        with pytest.raises(ValueError, match="tau"):
            ph.advance(bad)
    np.testing.assert_array_equal(ph.q, before.q)
    with pytest.raises(TypeError, match="SpatialArm"):
        from conftest import seed_arm

        SpatialPhysics(seed_arm(), dt=1e-3, substeps=2)


def _run(physics, tau, steps):
    out = []
    for _ in range(steps):
        physics.advance(tau)
        out.append(physics.q.copy())
    return np.array(out)


def test_the_mujoco_engine_and_the_native_engine_agree(panda):
    """MuJoCo compiles the URDF itself (meshes and all), the native engine integrates
    Pinocchio's dynamics: with no friction and no contact, 2 s agree to 1e-6 rad."""
    qd0 = np.array([0.2, -0.1, 0.3, 0.1, -0.2, 0.4, 0.1])
    tau = np.array([1.0, 2.0, -1.0, 0.5, 0.2, -0.1, 0.05])
    _assert_engines_agree(panda, Q0, qd0, tau)


def _assert_engines_agree(arm, q0, qd0, tau) -> None:
    """Both engines from (q0, qd0) under a constant tau for 2 s: within 1e-6 rad, and moved."""
    from arm_sim.spatial_mujoco import SpatialMujocoPhysics

    runs = []
    for cls in (SpatialPhysics, SpatialMujocoPhysics):
        ph = cls(arm, dt=1e-3, substeps=2)
        ph.reset(q0, qd0)
        runs.append(_run(ph, tau, 2000))
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-6
    assert np.max(np.abs(runs[0][-1] - q0)) > 0.1  # they moved


def test_the_mujoco_engine_keeps_friction_and_limits(panda):
    from arm_sim.spatial_mujoco import SpatialMujocoPhysics

    fr = Friction.create(7, viscous=[0.5] * 7, coulomb=[0.2] * 7, static=[0.3] * 7)
    limits = (panda.lower, panda.upper)
    ph = SpatialMujocoPhysics(panda, fr, dt=1e-3, substeps=2, joint_limits=limits)
    assert ph.engine == "mujoco"
    np.testing.assert_allclose(ph.model.dof_damping, 0.5)
    assert ph.model.jnt_limited.all()
    ph.reset(Q0)
    q = _run(ph, np.zeros(7), 1500)  # it falls onto joint 2's and 4's stops, and rests
    assert np.all(q >= panda.lower - LIMIT_TOLERANCE) and np.all(q <= panda.upper + LIMIT_TOLERANCE)
    native = SpatialPhysics(panda, fr, dt=1e-3, substeps=2, joint_limits=limits)
    native.reset(Q0)
    qn = _run(native, np.zeros(7), 300)  # before any stop (measured 1.2e-4: the dry friction
    # held over each step where the native engine re-evaluates it, as the planar engines)
    assert np.max(np.abs(qn - q[:300])) < 5e-4


def test_the_engines_agree_on_the_ur5_whose_urdf_carries_gazebo_plug_ins():
    """The UR5's URDF names a Gazebo plug-in library and transmissions: MuJoCo's engine
    leaves what it does not simulate out, and agrees with the native one over 2 s."""
    from arm_sim.spatial_mujoco import spatial_mjcf

    ur5 = SpatialArm(**ARMS["ur5"])
    assert "gazebo" not in spatial_mjcf(ur5) and "transmission" not in spatial_mjcf(ur5)
    q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    qd0 = np.array([0.2, -0.1, 0.3, 0.1, -0.2, 0.4])
    tau = np.array([1.0, 2.0, -1.0, 0.5, 0.2, -0.1])
    _assert_engines_agree(ur5, q0, qd0, tau)
