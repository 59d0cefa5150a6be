"""The simulator node's parameter table (:data:`SIMULATOR`): the arm and its physics, the
start-up, the faults and the world it draws, and what it builds (:class:`SimulatorSetup`).
Registered under the entry-point group ``arm.parameters`` (see setup.py), so a scenario is
validated against every node it configures."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from arm_msgs_py.paramspec import NodeParameters, ParamError, ParamSpec
from arm_msgs_py.sources import GRAPH_ID, check_graph_id
from arm_sim.arm_params import (
    ARM_PARAMS,
    TORQUE_LIMITS,
    arm_from_params,
    arm_joints,
    joint_limits,
    per_joint_problems,
    torque_limits,
)
from arm_sim.model import PlanarArm
from arm_sim.physics import STICTION_VELOCITY, STRIBECK_VELOCITY, ArmPhysics, Friction
from arm_sim.world import WORLD_PARAMS, Obstacles

__all__ = [
    "SIMULATOR",
    "SimulatorSetup",
    "physics_from_params",
]

_PHYSICS_PARAMS = (
    *ARM_PARAMS,
    ParamSpec(
        "friction.viscous",
        "double_array",
        [0.0, 0.0, 0.0],
        "viscous friction F_v per joint [N m s/rad]; [] = none",
        low=0.0,
        read_only=True,
        per_joint="each_or_none",
    ),
    ParamSpec(
        "friction.coulomb",
        "double_array",
        [0.0, 0.0, 0.0],
        "Coulomb friction F_c per joint [N m]; [] = none",
        low=0.0,
        read_only=True,
        per_joint="each_or_none",
    ),
    ParamSpec(
        "friction.static",
        "double_array",
        [],
        "static (break-away) friction F_s >= F_c per joint [N m]; [] = coulomb",
        low=0.0,
        read_only=True,
        per_joint="each_or_none",
    ),
    ParamSpec(
        "friction.stribeck_velocity",
        "double",
        STRIBECK_VELOCITY,
        "Stribeck velocity v_s [rad/s]",
        low=1e-6,
        read_only=True,
    ),
    ParamSpec(
        "friction.stiction_velocity",
        "double",
        STICTION_VELOCITY,
        "width of the smooth stiction region v_eps [rad/s]",
        low=1e-6,
        read_only=True,
    ),
    dataclasses.replace(TORQUE_LIMITS, read_only=True),  # the actuators the simulator has
    ParamSpec(
        "initial_positions",
        "double_array",
        [0.0, 0.0, 0.0],
        "q at t = 0 [rad]",
        read_only=True,
        per_joint="each",
    ),
    ParamSpec(
        "initial_velocities",
        "double_array",
        [],
        "qd at t = 0 [rad/s]; [] = zeros",
        read_only=True,
        per_joint="each_or_none",
    ),
    ParamSpec(
        "control_period",
        "double",
        0.001,
        "control period dt: one command is held per period [s]",
        low=1e-5,
        high=1.0,
        read_only=True,
    ),
    ParamSpec(
        "substeps",
        "integer",
        2,
        "RK4 steps inside one control period",
        low=1,
        high=1000,
        read_only=True,
    ),
    ParamSpec(
        "engine",
        "string",
        "native",
        "native: the compiled RK4 of the assignment's dynamics and friction, joint limits as "
        "plastic stops, no contacts; mujoco: MuJoCo (RK4) from the same parameters, with "
        "contacts between the links and the obstacles and the joint limits as its ranges",
        choices=("native", "mujoco"),
        read_only=True,
    ),
    ParamSpec(
        "mode",
        "string",
        "lockstep",
        "lockstep: wait for the command of each state (deterministic, as fast as the graph allows); "
        "realtime: step on the wall clock with the latest command held",
        choices=("lockstep", "realtime"),
        read_only=True,
    ),
    ParamSpec(
        "realtime_priority",
        "integer",
        50,
        "SCHED_FIFO priority of the real-time stepping thread (50, as ros2_control's "
        "controller_manager uses); 0 = the normal scheduler.  Without the permission (root, "
        "CAP_SYS_NICE or an rtprio limit) it says so once and steps at normal priority",
        low=0,
        high=99,
        read_only=True,
    ),
    ParamSpec(
        "command_timeout",
        "double",
        1.0,
        "wall time without a command after which the simulator applies the safe torque [s]",
        low=1e-3,
        high=60.0,
    ),
    ParamSpec(
        "clock_every",
        "integer",
        10,
        "publish /clock every this many ticks (10: 100 Hz at 1 kHz, as gazebo_ros publishes it; "
        "every node with use_sim_time wakes for each /clock message)",
        low=1,
        high=100000,
    ),
    ParamSpec(
        "pose_every",
        "integer",
        1,
        "publish /arm/ee_pose every this many ticks (1: every state, so a recording has the "
        "end-effector pose of each one)",
        low=1,
        high=100000,
    ),
    ParamSpec(
        "marker_every",
        "integer",
        10,
        "publish /arm/markers every this many ticks; the drawn path gets a point as often",
        low=1,
        high=100000,
    ),
    ParamSpec(
        "path_length",
        "integer",
        200,
        "end-effector path points drawn in /arm/markers (one per marker_every ticks)",
        low=0,
        high=100000,
    ),
)


def physics_from_params(p: Mapping[str, Any]) -> tuple[ArmPhysics, np.ndarray, np.ndarray]:
    """``(physics, q0, qd0)`` from the simulator parameters."""
    arm = arm_from_params(p)
    n = arm.n
    world = Obstacles.from_params(p)
    spatial = not isinstance(arm, PlanarArm)
    world.check_arm(spatial, f"the arm of {arm.urdf_path.name}" if spatial else "the planar arm")
    try:
        friction = Friction.create(
            n,
            viscous=p["friction.viscous"] or 0.0,
            coulomb=p["friction.coulomb"] or 0.0,
            static=p["friction.static"] or None,
            stribeck_velocity=p["friction.stribeck_velocity"],
            stiction_velocity=p["friction.stiction_velocity"],
        )
        common = dict(
            torque_limits=torque_limits(p, n, arm),
            dt=p["control_period"],
            substeps=int(p["substeps"]),
            joint_limits=joint_limits(p, n),
        )
        if spatial:
            physics = _spatial_physics(arm, p, friction, common, world)
        elif p["engine"] == "mujoco":
            from arm_sim.mujoco_engine import MujocoPhysics  # loads mujoco only when chosen

            physics = MujocoPhysics(
                arm,
                friction,
                **common,
                obstacles=world.segments,
                infinite_lines=world.infinite_lines,
                link_radius=float(p["arm.link_radius"]),
                obstacle_radius=world.radius,
            )
        else:
            physics = ArmPhysics(arm, friction, **common)
    except ValueError as exc:
        raise ParamError(str(exc)) from exc
    q0 = np.asarray(p["initial_positions"], dtype=float)
    qd0 = np.asarray(p["initial_velocities"] or [0.0] * n, dtype=float)
    if q0.shape != (n,):
        raise ParamError(f"initial_positions: expected {n} values for {n} links, got {q0.size}")
    if qd0.shape != (n,):
        raise ParamError(f"initial_velocities: expected {n} values (or []), got {qd0.size}")
    outside = np.flatnonzero((q0 < physics.lower) | (q0 > physics.upper))
    if outside.size:
        raise ParamError(
            f"initial_positions: joint(s) {outside.tolist()} start beyond the joint limits "
            f"({q0[outside].tolist()} outside lower {physics.lower[outside].tolist()}, upper "
            f"{physics.upper[outside].tolist()}): move the start inside, or widen "
            "arm.joint_lower_limits / arm.joint_upper_limits"
        )
    return physics, q0, qd0


def _spatial_physics(
    arm, p: Mapping[str, Any], friction: Friction, common: dict, world: Obstacles
) -> ArmPhysics:
    """A spatial arm's engine: Pinocchio's ABA with the same RK4 (native), or MuJoCo's
    compilation of the same URDF."""
    if p["engine"] == "mujoco":
        from arm_sim.spatial_mujoco import SpatialMujocoPhysics  # loads mujoco only then

        return SpatialMujocoPhysics(arm, friction, **common, obstacles=world)
    from arm_sim.spatial_physics import SpatialPhysics

    return SpatialPhysics(arm, friction, **common)


class SimulatorSetup(NamedTuple):
    physics: ArmPhysics
    q0: np.ndarray  # (N,) [rad]
    qd0: np.ndarray  # (N,) [rad/s]
    obstacles: Obstacles
    params: Mapping[str, Any]  # every simulator parameter, checked


def _build_simulator(p: Mapping[str, Any]) -> SimulatorSetup:
    check_graph_id(p["graph_id"])
    physics, q0, qd0 = physics_from_params(p)
    joint_limits(p, physics.arm.n)  # checked here: the URDF states them
    return SimulatorSetup(physics, q0, qd0, Obstacles.from_params(p), dict(p))


# the simulator node: physics, drawing, start-up and faults, and the world it draws
SIMULATOR_PARAMS = (
    *_PHYSICS_PARAMS,
    GRAPH_ID,
    ParamSpec(
        "wait_for_subscribers",
        "integer",
        1,
        "lockstep starts when this many subscribers listen to /joint_states",
        low=0,
        high=100,
    ),
    ParamSpec(
        "start_delay",
        "double",
        0.25,
        "wall time to wait once the subscribers are there, so every topic's discovery settles [s]",
        low=0.0,
        high=60.0,
    ),
    ParamSpec(
        "stop_time",
        "double",
        0.0,
        "sim time at which the simulator stops stepping and holds (0 = run until stopped) [s]",
        low=0.0,
    ),
    ParamSpec(
        "safe_damping",
        "double",
        2.0,
        "joint damping D of the safe torque g(q) - D qd [N m s/rad]",
        low=0.0,
        high=1e4,
    ),
    ParamSpec(
        "hold_at",
        "double_array",
        [],
        "lockstep: sim times [s] at which the simulator holds before it publishes the state "
        "of the first tick at or after each, until that time is taken out of this list (bringup "
        "makes its timed parameter changes there, so they land on that tick, every run alike)",
        low=0.0,
    ),
)
SIMULATOR = NodeParameters(
    "simulator",
    (*SIMULATOR_PARAMS, *WORLD_PARAMS),
    _build_simulator,
    arm_joints,
    per_joint_problems,
)
