"""The controller at the edges, closed loop offline through the code the nodes run:
obstacles at any speed and for the whole arm, many segments, actuator limits at a
singularity, and the disturbance observer against the plant's unmodelled friction.

Every clearance is measured from the run's joint angles with the world's plain-numpy
geometry (:meth:`arm_sim.world.Obstacles.link_distances`), not with the controller's
kernels."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from arm_control import controller as controller_module
from arm_control.metrics import clearances, compute_metrics
from arm_control.offline import run_scenario
from arm_sim.scenario import load_scenario
from arm_sim.world import Obstacles

FIXTURES = Path(__file__).resolve().parent / "fixtures"  # the tests' own scenarios
LIMITS = np.array([150.0, 80.0, 40.0])  # the scenarios' actuators


def scenario(name):
    return load_scenario(FIXTURES / f"{name}.yaml")


def round_obstacle(center, radius, segments):
    """A closed polygon of ``segments`` segments around a circle, flat x1 y1 x2 y2."""
    a = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    pts = np.column_stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)])
    return np.concatenate([pts[:-1], pts[1:]], axis=1).ravel().tolist()


@pytest.fixture
def commands(monkeypatch):
    """Every torque the controller commands during the runs of a test."""
    seen = []
    update = controller_module.Controller.update

    def recording(self, *args, **kwargs):
        out = update(self, *args, **kwargs)
        seen.append((out.tau.copy(), out.fallback))
        return out

    monkeypatch.setattr(controller_module.Controller, "update", recording)
    return seen


def run(scen, **controller):
    s = copy.deepcopy(scen)
    s.sections["controller"].update(controller)
    return run_scenario(s)


def faster(scen, duration):
    s = copy.deepcopy(scen)
    s.sections["trajectory"]["times"] = [0.0, duration]
    return s


@pytest.mark.parametrize("duration", [4.0, 2.0, 1.0, 0.7, 0.5])
def test_speed_sweep_against_the_wall_keeps_every_body_outside_beta(duration, commands):
    """Q5's path in 4 s down to 0.5 s (the end effector at up to ~6 m/s): the end effector
    and every link stay outside beta, the goal is reached, no command exceeds the
    actuators and the stack never falls back."""
    scen = faster(scenario("q5_obstacle_avoidance"), duration)
    d = run_scenario(scen)
    world = Obstacles.from_params(scen.common)
    ee, links = clearances(d, world)
    assert ee.min() >= world.safety_distance, ee.min()
    assert links.min() >= world.safety_distance, links.min(axis=0)
    np.testing.assert_allclose(d.ee[-1, 1:], [0.8, 2.0], atol=0.02)
    taus = np.array([t for t, _ in commands])
    assert np.all(np.abs(taus) <= LIMITS)
    assert all(f is None for _, f in commands)


def test_the_fast_run_without_the_barrier_enters_beta():
    """The sweep can fail: the same 0.5 s run without the obstacle task enters beta."""
    scen = faster(scenario("q5_obstacle_avoidance"), 0.5)
    d = run(scen, task_stack=["operational", "posture"])
    world = Obstacles.from_params(scen.common)
    assert clearances(d, world)[0].min() < world.safety_distance


def test_a_link_that_would_cross_a_wall_is_held_off_by_the_whole_arm_rows():
    """A short wall the end effector's path clears by 0.8 m but the second link sweeps
    through: with only the end effector's rows the link crosses it; with the whole arm's
    rows no body comes within beta."""
    scen = copy.deepcopy(scenario("q5_obstacle_avoidance"))
    scen.common["obstacles.segments"] = [1.4, -0.05, 1.4, 0.25]
    world = Obstacles.from_params(scen.common)
    ee_only = run(scen, **{"tasks.obstacle.whole_arm": False})
    ee, links = clearances(ee_only, world)
    assert ee.min() > 0.5  # the end effector never comes near it
    assert links[:, 1].min() == 0.0  # link 2 goes through the wall
    whole = run(scen, **{"tasks.obstacle.whole_arm": True})
    ee, links = clearances(whole, world)
    assert min(ee.min(), links.min()) >= world.safety_distance, links.min(axis=0)
    assert links[:, 1].min() < world.safety_distance + 0.05  # link 2 is the one held


@pytest.mark.parametrize("duration", [4.0, 0.5])
def test_a_round_obstacle_of_100_segments_on_the_path(duration, commands):
    """100 segments = 400 barrier rows each tick: the stack is evaluated every tick, the
    arm goes around and reaches the goal, nothing comes within beta."""
    scen = faster(scenario("q5_obstacle_avoidance"), duration)
    scen.common["obstacles.segments"] = round_obstacle((1.65, 1.2), 0.25, 100)
    d = run_scenario(scen)
    world = Obstacles.from_params(scen.common)
    ee, links = clearances(d, world)
    assert min(ee.min(), links.min()) >= world.safety_distance
    np.testing.assert_allclose(d.ee[-1, 1:], [0.8, 2.0], atol=0.02)
    assert all(f is None for _, f in commands)
    assert np.nanmax(np.nansum(d.activation["obstacle"], axis=1)) >= 1  # rows were needed


def test_an_out_of_reach_target_keeps_every_command_within_the_limits(commands):
    """Q3's stack driven to a point 1 m beyond reach: the arm stretches out to the
    singularity and stays there; every command is finite and within the limits, and the
    plant never has to clip."""
    scen = copy.deepcopy(scenario("q3_operational_space"))
    scen.sections["trajectory"]["coordinates"] = ["x", "y"]
    scen.sections["trajectory"]["waypoints"] = [2.0, 1.0, 3.5, 1.5]
    scen.sections["controller"]["tasks.operational.coordinates"] = ["x", "y"]
    scen.sections["controller"]["task_stack"] = ["operational", "posture"]
    d = run_scenario(scen)
    taus = np.array([t for t, _ in commands])
    assert np.all(np.isfinite(taus))
    assert np.all(np.abs(taus) <= LIMITS)
    np.testing.assert_array_equal(d.tau[:-1], taus[:-1])  # applied = commanded: no clipping
    reach = np.hypot(d.ee[:, 1], d.ee[:, 2])
    assert reach.max() > 2.98  # it did stretch out
    # without the controller's limits the same run asks for more than the actuators
    commands.clear()
    unlimited = copy.deepcopy(scen)
    unlimited.sections["controller"]["torque_limits"] = []
    run_scenario(unlimited)
    assert np.any(np.abs(np.array([t for t, _ in commands])) > LIMITS)


OBSERVER = {"disturbance_observer.enabled": True, "disturbance_observer.gain": 50.0}


@pytest.mark.parametrize(
    ("name", "task"), [("q2_joint_space", "joint"), ("q3_operational_space", "operational")]
)
def test_the_disturbance_observer_cuts_the_friction_tracking_error_fivefold(name, task):
    off = compute_metrics(run(scenario(name)))["tasks"][task]["rms_error"]
    on = compute_metrics(run(scenario(name), **OBSERVER))["tasks"][task]["rms_error"]
    assert on * 5.0 <= off, (on, off)


def test_q4_settles_at_30_degrees_per_joint_with_the_observer():
    """Without it the plant's Coulomb friction and stiction stop the posture's creep short
    of 30 / 30 / 30 deg (and with the plant's friction removed it is exactly there); with
    the observer every joint is within 0.1 deg of 30 at 5 s."""
    scen = scenario("q4_task_hierarchy")
    off = np.degrees(run(scen).q[-1])
    assert np.abs(off - 30.0).max() > 0.5
    frictionless = copy.deepcopy(scen)
    for key in ("friction.viscous", "friction.coulomb", "friction.static"):
        frictionless.sections["simulator"][key] = [0.0, 0.0, 0.0]
    np.testing.assert_allclose(np.degrees(run(frictionless).q[-1]), 30.0, atol=0.01)
    d = run(scen, **OBSERVER)
    assert d.t[-1] == pytest.approx(5.0)
    np.testing.assert_allclose(np.degrees(d.q[-1]), 30.0, atol=0.1)


def test_the_observer_estimates_a_known_disturbance_on_the_exact_model(rng):
    """On a frictionless plant pushed by a known constant joint torque that the
    controller is not told about, the observer's residual converges to that torque
    (first-order lag 1/K_O: within 1 % after 5 time constants), whatever the motion."""
    from arm_control.observer import MomentumObserver
    from arm_sim.physics import ArmPhysics

    from conftest import random_arm

    arm = random_arm(rng, 3)
    physics = ArmPhysics(arm, dt=0.001, substeps=2)
    physics.reset(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3))
    push = np.array([0.7, -0.4, 0.25])  # [N m] unknown to the observer
    gain = 50.0
    obs = MomentumObserver(arm, gain)
    tau_prev = None
    for k in range(int(0.1 / 0.001) + 1):  # 5 time constants
        terms = arm.terms(physics.q, physics.qd)
        r = obs.update(k * 0.001, terms, tau_prev)
        tau = terms.gravity + 2.0 * np.sin(3.0 * k * 0.001) - 1.5 * terms.qd  # some motion
        physics.advance(tau + push)
        tau_prev = tau
    np.testing.assert_allclose(r, push, atol=0.01 * np.abs(push).max())
