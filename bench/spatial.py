"""The spatial arm's figures (`make bench` section ``spatial``): the Franka Panda's model,
its two engines and a controller tick, beside a peer written as a user would write it
(Pinocchio's operational-space law on one frame and MuJoCo's step, no stack)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

PANDA = dict(
    urdf="package://example-robot-data/robots/panda_description/urdf/panda.urdf",
    end_effector="panda_hand_tcp",
)
Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])


def _peer_tick(arm, mj_model):
    """A user's operational-space loop: Pinocchio's terms of one frame, the law
    ``tau = J^T Lambda (a_ref - Jdot qd) + nle``, and MuJoCo's step."""
    import mujoco
    import pinocchio as pin

    m, d = arm.model, arm.model.createData()
    fid = m.getFrameId(arm.end_effector_frame)
    mjd = mujoco.MjData(mj_model)
    mjd.qpos[:] = Q0
    a_ref = np.zeros(6)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def tick():
        q, v = mjd.qpos, mjd.qvel
        pin.computeAllTerms(m, d, q, v)
        J = pin.getFrameJacobian(m, d, fid, lwa)
        pin.forwardKinematics(m, d, q, v, np.zeros(7))
        jdq = pin.getFrameClassicalAcceleration(m, d, fid, lwa).vector
        M = np.triu(d.M) + np.triu(d.M, 1).T
        Minv_JT = np.linalg.solve(M, J.T)
        lam = np.linalg.inv(J @ Minv_JT + 1e-6 * np.eye(6))
        mjd.qfrc_applied[:] = J.T @ (lam @ (a_ref - jdq)) + d.nle
        mujoco.mj_step(mj_model, mjd)

    return tick


def bench_spatial(row: Callable, per_call_us: Callable) -> None:
    from arm_control.controller import Controller, build_stack
    from arm_msgs_py.reference import Reference
    from arm_sim.spatial_arm import SpatialArm
    from arm_sim.spatial_mujoco import SpatialMujocoPhysics
    from arm_sim.spatial_physics import SpatialPhysics
    from arm_sim.world import Obstacles

    arm = SpatialArm(**PANDA)
    qd = np.full(7, 0.3)
    out = arm.new_terms()
    row(
        "panda: terms(q, qd, out) (Pinocchio)",
        per_call_us(lambda: arm.terms(Q0, qd, out), 5000),
        "us/call",
    )
    for cls in (SpatialPhysics, SpatialMujocoPhysics):
        ph = cls(arm, dt=1e-3, substeps=2)
        ph.reset(Q0)
        tau = arm.gravity_torques(Q0)
        us = per_call_us(lambda ph=ph, tau=tau: ph.advance(tau), 2000)
        row(f"panda: physics step, {ph.engine} (1 ms, 2 RK4 substeps)", us, "us/step")
    p = Controller.check(
        {"task_stack": ["operational", "posture"], "tasks.posture.target": Q0.tolist()}
    )
    ctrl = Controller(arm, build_stack(p, arm, Obstacles.from_params({})), p)
    pos, R = arm.frame_pose(Q0)
    from arm_control import so3

    sp = Reference.at_rest(arm.coordinates, [*(pos + 0.05), *so3.log(R)])
    tick_us = per_call_us(lambda: ctrl.update(0.0, Q0, qd, sp), 2000)
    row(
        "panda: controller tick, operational (6) > posture",
        tick_us,
        "us/tick",
        "<= 50 us",
        tick_us <= 50.0,
    )
    # the showcase's stack: four levels, the obstacle rows of ten link capsules against a
    # post, a box and the table (30 rows)
    from pathlib import Path

    from arm_sim.scenario import check_scenario, load_scenario

    scen = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "panda_obstacles.yaml"
    full = check_scenario(load_scenario(scen), required=("controller",))["controller"].controller
    obstacle = next(t for t in full.stack.tasks if t.name == "obstacle")
    state = full.update(0.0, Q0, qd, sp).state
    rows = np.empty((obstacle.dim, arm.n + 4))
    row(
        f"panda: obstacle rows ({obstacle.dim}: link capsules x post, box, table)",
        per_call_us(lambda: obstacle.fill(state, obstacle.fixed_reference, rows), 2000),
        "us/call",
    )
    full_us = per_call_us(lambda: full.update(0.0, Q0, qd, sp), 2000)
    row(
        "panda: controller tick, joint_limits > obstacle > operational > posture",
        full_us,
        "us/tick",
        "<= 50 us",
        full_us <= 50.0,
    )
    plant = SpatialMujocoPhysics(arm, dt=1e-3, substeps=2)
    plant.reset(Q0)

    def loop_tick():
        out = ctrl.update(0.0, plant.q, plant.qd, sp)
        plant.advance(out.tau)

    ours = per_call_us(loop_tick, 1000)
    peer = per_call_us(_peer_tick(arm, plant.model), 1000)
    row("panda: offline loop tick (controller + MuJoCo step)", ours, "us/tick")
    row("panda: peer loop tick (Pinocchio OSC + MuJoCo step)", peer, "us/tick")
    factor = 1e3 / ours
    row("panda: offline real-time factor (1 kHz)", factor, "x", ">= 10", factor >= 10.0)
    assert math.isfinite(factor)
