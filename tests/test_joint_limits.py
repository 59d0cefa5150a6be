"""The joint-limit barrier (task joint_limits): its rows against finite differences, and
in closed loop a joint asked beyond its limit stays inside by the margin, at any speed
the actuators can stop from, while the other joints keep tracking."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from arm_control.controller import Controller
from arm_control.offline import run_scenario
from arm_control.state import ControlState
from arm_msgs_py.paramspec import ParamError
from arm_sim.scenario import load_scenario

Q2 = Path(__file__).parent / "fixtures" / "q2_joint_space.yaml"
LOWER, UPPER = [-2.0, 0.0, -2.0], [2.0, 0.65, 2.0]


def limited(duration_scale: float = 1.0, stack=("joint_limits", "joint")):
    """Q2 with joint 2 (from 0.524 rad) limited to [0, 0.65] rad while its cubic goes to 0.785."""
    scen = copy.deepcopy(load_scenario(Q2))
    for section in ("simulator", "controller"):
        scen.sections[section]["arm.joint_lower_limits"] = LOWER
        scen.sections[section]["arm.joint_upper_limits"] = UPPER
    scen.sections["controller"]["task_stack"] = list(stack)
    scen.sections["controller"]["tasks.joint_limits.kp"] = 400.0
    scen.sections["controller"]["tasks.joint_limits.kd"] = 40.0
    scen.sections["trajectory"]["times"] = [0.0, 3.0 * duration_scale]
    return scen


def test_rows_match_finite_differences(rng):
    ctrl = Controller.from_params(
        {
            "task_stack": ["joint_limits"],
            "arm.joint_lower_limits": LOWER,
            "arm.joint_upper_limits": UPPER,
        }
    )
    task = ctrl.stack.tasks[0]
    for _ in range(20):
        q, qd = rng.uniform(-1.5, 1.5, 3), rng.normal(size=3)
        state = ControlState.compute(ctrl.arm, 0.0, q, qd)
        terms = task.evaluate(state, task.fixed_reference)
        h = 1e-6
        J_fd = np.column_stack(
            [
                (
                    task.value(ControlState.compute(ctrl.arm, 0.0, q + h * e, qd))
                    - task.value(ControlState.compute(ctrl.arm, 0.0, q - h * e, qd))
                )
                / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(terms.J, J_fd, atol=1e-8)
        # J-dot qd: d/dt of J qd along the motion (J is constant here: zero)
        s2 = ControlState.compute(ctrl.arm, 0.0, q + h * qd, qd)
        jdq_fd = (task.evaluate(s2, task.fixed_reference).J @ qd - terms.J @ qd) / h
        np.testing.assert_allclose(terms.Jdot_qd, jdq_fd, atol=1e-8)
        d = task.value(state)
        np.testing.assert_allclose(
            terms.acceleration,
            -40.0 * 0.0 + (-task.kd * (terms.J @ qd) - task.kp * (d - task.margin)),
        )
        np.testing.assert_allclose(terms.error, task.margin - d)


def test_a_joint_asked_beyond_its_limit_stays_inside_by_the_margin_and_the_others_track():
    run = run_scenario(limited())
    free = run_scenario(limited(stack=("joint",)))
    margin = 0.05
    # without the task the plant's stop halts the joint at the limit (it would go to 0.785)
    assert free.q[:, 1].max() <= UPPER[1]
    np.testing.assert_allclose(free.q[-500:, 1], UPPER[1], atol=1e-12)
    assert run.q[:, 1].max() <= UPPER[1] - margin + 1e-3, run.q[:, 1].max()
    assert run.q[:, 1].min() >= LOWER[1] + margin - 1e-3
    # joints 1 and 3 keep tracking their cubics
    for j, c in ((0, "joint1"), (2, "joint3")):
        err = run.setpoint[c][:, 0] - run.q[:, j]
        assert np.nanmax(np.abs(err[-500:])) < 0.02, (c, np.nanmax(np.abs(err[-500:])))


@pytest.mark.parametrize("scale", [0.5, 0.2, 0.1])
def test_the_barrier_holds_at_any_speed_the_actuators_can_stop_from(scale):
    """The cubic in 1.5, 0.6 and 0.3 s instead of 3 s: joint 2 stays inside its limit, and
    every command is within the torque limits."""
    run = run_scenario(limited(scale), duration=1.5)
    # the barrier's own bound (the margin), not the plant's stop behind it
    assert run.q[:, 1].max() <= UPPER[1] - 0.05 + 2e-3, run.q[:, 1].max()
    assert np.all(np.abs(run.tau) <= np.array([150.0, 80.0, 40.0]) + 1e-9)


def test_it_needs_limits_and_an_overdamped_bound():
    with pytest.raises(ParamError, match="needs joint limits"):
        Controller.from_params({"task_stack": ["joint_limits"]})
    base = {"arm.joint_lower_limits": LOWER, "arm.joint_upper_limits": UPPER}
    with pytest.raises(ParamError, match="kd\\^2 >= 4 kp"):
        Controller.from_params(
            {**base, "task_stack": ["joint_limits"], "tasks.joint_limits.kd": 1.0}
        )
    with pytest.raises(ParamError, match="lower < upper"):
        Controller.from_params(
            {"arm.joint_lower_limits": [0.0] * 3, "arm.joint_upper_limits": [0.0] * 3}
        )
    assert math.isclose(Controller.from_params(base).stack.singularity_threshold, 1e-3)


# ------------------------------------------------------------ the plant's hard stop


def falling_arm(lower, upper, friction=None, substeps=2):
    from arm_sim.model import PlanarArm
    from arm_sim.physics import ArmPhysics

    arm = PlanarArm([1.0] * 3, [1.0] * 3, [0.5] * 3, [1.0 / 12.0] * 3)
    return ArmPhysics(arm, friction, dt=1e-3, substeps=substeps, joint_limits=(lower, upper))


def test_the_native_stop_holds_every_joint_inside_and_never_adds_energy():
    # no torque, no friction: the arm falls from horizontal onto stops on every joint,
    # hitting them at speed, bouncing on none (plastic), and rests there
    lower, upper = [-1.0, -0.3, -0.2], [1.0, 0.3, 0.2]
    phys = falling_arm(lower, upper)
    phys.reset([0.0, 0.25, -0.15], [0.0, 3.0, -3.0])
    e0 = phys.energy()
    energies, worst, hits = [], 0.0, 0
    for _ in range(4000):
        phys.advance(np.zeros(3))
        q = phys.q
        worst = max(worst, float(np.max(np.r_[lower - q, q - upper])))
        hits += int(np.any(np.isclose(q, lower, atol=1e-12) | np.isclose(q, upper, atol=1e-12)))
        energies.append(phys.energy())
    energies = np.array(energies)
    assert worst <= 0.0  # a state is never beyond a stop (the 1e-3 rad bound, with room)
    assert hits > 1000  # it did lean on the stops
    assert energies.max() <= e0 + 1e-9  # never above the start
    # between two ticks the energy only falls (each stop dissipates; free flight keeps it)
    assert np.diff(energies).max() <= 1e-9, np.diff(energies).max()
    assert energies[-1] < e0 - 0.1  # the impacts took energy out
    # joint 1 swings freely under the others' stops; it ends swinging, not pinned
    assert abs(phys.q[0]) <= 1.0


def test_a_joint_pushed_into_its_stop_rests_on_it_while_the_others_move():
    # joint 2 is driven into its upper stop by a constant torque; joint 1 is driven too
    lower, upper = [-3.0, -0.5, -3.0], [3.0, 0.5, 3.0]
    phys = falling_arm(lower, upper)
    phys.reset([0.0, 0.0, 0.0])
    for _ in range(2000):
        g = phys.arm.gravity_torques(phys.q)
        phys.advance(g + np.array([0.5, 20.0, 0.0]))
        assert phys.q[1] <= 0.5
    assert phys.q[1] == pytest.approx(0.5)
    assert abs(phys.qd[1]) < 1e-9
    assert phys.q[0] > 0.05  # joint 1 went on moving


def test_a_start_beyond_a_limit_is_refused_with_the_fix():
    from arm_sim.simulator_params import SIMULATOR

    p = {
        "arm.joint_lower_limits": [-1.0, -1.0, -1.0],
        "arm.joint_upper_limits": [1.0, 1.0, 1.0],
        "initial_positions": [0.0, 1.5, 0.0],
    }
    with pytest.raises(ParamError, match=r"initial_positions: joint\(s\) \[1\].*widen"):
        SIMULATOR.validate(p)
