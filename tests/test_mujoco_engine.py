"""The MuJoCo engine (simulator ``engine: mujoco``) against the native one, and against
contact: where no contact and no friction act they integrate the same equations; a
wall stops the arm, with a normal force that balances the push; the joint ranges hold."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from arm_control.offline import run_scenario
from arm_sim.model import PlanarArm
from arm_sim.mujoco_engine import LIMIT_TOLERANCE, MujocoPhysics
from arm_sim.physics import ArmPhysics
from arm_sim.scenario import load_scenario
from arm_sim.world import Obstacles

FIXTURES = Path(__file__).parent / "fixtures"
FRICTION = ("friction.viscous", "friction.coulomb", "friction.static")


def scenario(name: str, engine: str, friction: bool = True, **simulator):
    scen = copy.deepcopy(load_scenario(FIXTURES / f"{name}.yaml"))
    scen.sections["simulator"]["engine"] = engine
    scen.sections["simulator"].update(simulator)
    if not friction:
        for section in scen.sections.values():
            for key in FRICTION:
                if key in section:
                    section[key] = [0.0] * 3
    return scen


@pytest.mark.parametrize("name", ["q2_joint_space", "q4_task_hierarchy"])
def test_without_contact_and_friction_the_engines_agree_to_1e_6_rad(name):
    native = run_scenario(scenario(name, "native", friction=False), duration=5.0)
    mujoco = run_scenario(scenario(name, "mujoco", friction=False), duration=5.0)
    assert np.ptp(native.q, axis=0).max() > 0.3  # the arm moved
    assert np.abs(native.q - mujoco.q).max() < 1e-6
    assert np.abs(native.qd - mujoco.qd).max() < 1e-5


@pytest.mark.parametrize("name", ["q2_joint_space", "q4_task_hierarchy"])
def test_with_the_seed_friction_they_agree_to_1e_4_rad(name):
    """The dry friction is held over each MuJoCo step (the native engine evaluates it at
    each RK4 stage): the documented agreement, 1e-4 rad over 5 s."""
    native = run_scenario(scenario(name, "native"), duration=5.0)
    mujoco = run_scenario(scenario(name, "mujoco"), duration=5.0)
    err = np.abs(native.q - mujoco.q).max()
    assert 1e-12 < err < 1e-4, err  # not equal (the friction differs), but close


def test_open_loop_free_motion_agrees_and_the_built_model_is_the_arm():
    arm = PlanarArm([1.0, 0.8, 0.6], [1.2, 1.0, 0.7], [0.5, 0.4, 0.6], [0.1, 0.06, 0.02])
    a, b = ArmPhysics(arm, dt=1e-3, substeps=2), MujocoPhysics(arm, dt=1e-3, substeps=2)
    q0 = np.radians([-40.0, 60.0, 30.0])
    a.reset(q0, [0.5, -0.2, 0.9])
    b.reset(q0, [0.5, -0.2, 0.9])
    for _ in range(300):
        a.advance(np.zeros(3))
        b.advance(np.zeros(3))
    assert np.abs(a.q - b.q).max() < 1e-9
    assert abs(a.energy() - b.energy()) < 1e-9


# ------------------------------------------------------------------------ contact
WALL_Y = 0.6
GAP = 0.04 + 0.01  # the link's radius and the wall's


def pushed_into_a_wall(push: float, seconds: float = 2.0):
    """A one-link arm (1 m, 1 kg), from horizontal, under a wall at y = WALL_Y: gravity
    compensation plus the joint torque of ``push`` N along +y at the tip."""
    arm = PlanarArm([1.0], [1.0], [0.5], [1.0 / 12.0])
    wall = np.array([[0.5, WALL_Y, 1.5, WALL_Y]])
    ph = MujocoPhysics(arm, dt=1e-3, substeps=2, obstacles=wall, link_radius=0.04)
    ph.reset([0.0])
    history = []
    for _ in range(int(seconds * 1000)):
        ph.advance(arm.gravity_torques(ph.q) + np.array([push * np.cos(ph.q[0])]))
        history.append((ph.q[0], ph.contacts))
    return ph, history


@pytest.mark.parametrize("push", [5.0, 20.0, 60.0])
def test_a_wall_stops_the_arm_and_its_normal_force_balances_the_push(push):
    ph, history = pushed_into_a_wall(push)
    tip_y = np.sin([q for q, _ in history])
    # the link's centre line never crosses the wall's
    assert tip_y.max() < WALL_Y
    # it reached the wall and stays on it: the last half second in contact
    assert all(len(c.points) for _, c in history[-500:])
    # the steady penetration of the surfaces (the tip's cap into the wall's underside)
    penetration = GAP - (WALL_Y - tip_y[-500:])
    assert penetration.max() <= 5e-3, penetration.max()
    # the tip is pushed up with `push` N: the wall pushes back down with as much
    c = ph.contacts
    assert c.normal.sum() == pytest.approx(push, rel=0.05)
    np.testing.assert_allclose(c.total, [0.0, -push], atol=0.05 * push)
    assert np.all(c.links == 0)
    np.testing.assert_allclose(c.points[:, 1], WALL_Y - 0.01, atol=5e-3)  # on the wall


def test_q5_without_its_barrier_the_mujoco_arm_stops_at_the_wall_the_native_goes_through():
    def run(engine):
        scen = scenario("q5_obstacle_avoidance", engine)
        scen.sections["controller"]["task_stack"] = ["operational", "posture"]
        return run_scenario(scen, duration=4.0)

    arm = PlanarArm([1.0] * 3, [1.0] * 3, [0.5] * 3, [1.0 / 12.0] * 3)
    wall = Obstacles(np.array([[1.45, 1.25, 2.8, 1.25]]))

    def least_distance(run):
        joints = np.array([arm.joint_positions(q) for q in run.q[::10]])
        return wall.link_distances(joints).min()

    assert least_distance(run("native")) == 0.0  # a link crosses the wall: a drawing
    assert least_distance(run("mujoco")) >= GAP - 5e-3  # the wall holds it off


# ------------------------------------------------------------------- joint ranges


def test_mujoco_joint_ranges_hold_within_the_stated_tolerance():
    arm = PlanarArm([1.0] * 3, [1.0] * 3, [0.5] * 3, [1.0 / 12.0] * 3)
    lower, upper = [-1.0, -0.3, -0.2], [1.0, 0.3, 0.2]
    ph = MujocoPhysics(arm, dt=1e-3, substeps=2, joint_limits=(lower, upper))
    ph.reset([0.0, 0.25, -0.15], [0.0, 3.0, -3.0])
    worst = 0.0
    for k in range(3000):
        # the assignment's largest actuator torques, pushing every joint outward after 1 s
        tau = np.zeros(3) if k < 1000 else np.array([150.0, 80.0, -40.0])
        ph.advance(tau)
        worst = max(worst, float(np.max(np.r_[lower - ph.q, ph.q - upper])))
    assert worst <= LIMIT_TOLERANCE, worst
    assert ph.q[1] == pytest.approx(upper[1], abs=LIMIT_TOLERANCE)


def test_bad_torques_are_never_integrated():
    ph = MujocoPhysics(PlanarArm([1.0], [1.0], [0.5], [0.1]), dt=1e-3, substeps=2)
    ph.reset([0.3])
    for bad in ([np.nan], [np.inf], [1.0, 2.0]):
        with pytest.raises(ValueError, match="tau"):
            ph.advance(bad)
    assert ph.q[0] == 0.3 and ph.steps == 0
