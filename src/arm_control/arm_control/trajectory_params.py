"""The trajectory node's parameter table (:data:`TRAJECTORY`) and what it builds
(:class:`TrajectorySetup`).  Registered under the entry-point group ``arm.parameters``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from arm_control.errors import UnknownCoordinate
from arm_control.schedule import ScheduleOutputs, SetpointSchedule
from arm_control.setpoints import SetpointGenerator, measured_start
from arm_control.trajectories import KINDS, Trajectory
from arm_msgs_py.paramspec import NodeParameters, ParamError, ParamSpec
from arm_msgs_py.sources import GRAPH_ID, check_graph_id
from arm_sim.arm_params import ARM_PARAMS, arm_from_params, arm_joints, per_joint_problems
from arm_sim.robot_model import RobotModel
from arm_sim.world import WORLD_PARAMS, Obstacles

__all__ = [
    "TRAJECTORY",
    "TrajectorySetup",
    "trajectory_from_params",
    "trajectory_joints",
]

TRAJECTORY_PARAMS = (
    GRAPH_ID,
    ParamSpec(
        "coordinates",
        "string_array",
        ["joint1", "joint2", "joint3"],
        "the coordinates the trajectory drives: the arm's joints (joint1..N, or a URDF's "
        "names) and its frame's (theta, x, y for a planar arm; x, y, z, rx, ry, rz for a "
        "spatial one, the orientation a rotation vector, interpolated on SO(3))",
    ),
    ParamSpec("kind", "string", "cubic", "polynomial of each segment", choices=KINDS),
    ParamSpec(
        "times", "double_array", [0.0, 2.0], "waypoint times, strictly increasing [s, sim time]"
    ),
    ParamSpec(
        "waypoints",
        "double_array",
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "positions at the times, flat: one row of len(coordinates) per time [rad or m]",
    ),
    ParamSpec(
        "velocities",
        "double_array",
        [],
        "velocities at the waypoints, flat like waypoints; [] = automatic",
    ),
    ParamSpec(
        "start_from_measured",
        "bool",
        True,
        "replace the first waypoint by the measured value when the first state arrives",
    ),
    ParamSpec(
        "lookahead",
        "integer",
        20,
        "setpoints are kept published this many control periods ahead of the state",
        low=1,
        high=10000,
    ),
    ParamSpec(
        "num_joints",
        "integer",
        0,
        "number of arm joints, for checking coordinate names; 0 = as many as arm.link_lengths "
        "has (declare the arm once, under /**)",
        low=0,
        high=64,
    ),
    ParamSpec(
        "stop_time",
        "double",
        0.0,
        "sim time after which no more setpoints are published (0 = never): a drill for a lost "
        "trajectory, which the controller then holds at rest [s]",
        low=0.0,
    ),
    ParamSpec(
        "goal_speed",
        "double",
        0.5,
        "peak end-effector speed of the cubic to a goal on /arm/goal [m/s]",
        low=1e-3,
        high=10.0,
    ),
    # the arm: its kinematics give the start's measured pose (from the first state's
    # joint angles) and the reach a goal is checked against; the world's obstacles
    *ARM_PARAMS,
    *WORLD_PARAMS,
)


class TrajectorySetup(NamedTuple):
    trajectory: Trajectory
    start_from_measured: bool
    stop_time: float  # [s], 0 = never
    lookahead: int  # periods of setpoints kept published ahead
    arm: RobotModel  # its kinematics measure the start
    world: Obstacles  # what a goal's path keeps clear of

    def schedule(self, out: ScheduleOutputs) -> SetpointSchedule:
        """The publishing schedule of this trajectory, publishing into ``out``."""
        return SetpointSchedule(
            SetpointGenerator(self.trajectory, self.start_from_measured),
            out,
            lookahead=self.lookahead,
            measure=lambda q: measured_start(self.arm, q),
            stop_time=self.stop_time,
        )


def trajectory_from_params(p: Mapping[str, Any], arm: RobotModel | None = None) -> Trajectory:
    """The Trajectory of validated trajectory parameters (ParamError with the reason): of
    the arm's joints (by name) and its controlled frame's coordinates."""
    coords: Sequence[str] = p["coordinates"]
    arm = arm_from_params(p) if arm is None else arm
    known = arm.setpoint_coordinates
    bad = [c for c in coords if c not in known]
    if bad:
        raise UnknownCoordinate(f"coordinates: unknown {bad}; known: {list(known)}")
    m = len(coords)
    times = p["times"]
    flat = p["waypoints"]
    if m == 0 or len(flat) != m * len(times):
        raise ParamError(
            f"waypoints: expected len(times) * len(coordinates) = {len(times)} * {m} = "
            f"{len(times) * m} numbers, got {len(flat)}"
        )
    vel = p["velocities"]
    if vel and len(vel) != len(flat):
        raise ParamError(
            f"velocities: expected {len(flat)} numbers like waypoints (or []), got {len(vel)}"
        )

    def rows(values):
        return [list(values[i * m : (i + 1) * m]) for i in range(len(times))]

    try:
        return Trajectory(coords, times, rows(flat), rows(vel) if vel else None, p["kind"])
    except ValueError as exc:
        raise ParamError(str(exc)) from exc


def _build_trajectory(p: Mapping[str, Any]) -> TrajectorySetup:
    check_graph_id(p["graph_id"])
    world = Obstacles.from_params(p)  # for goals
    arm = arm_from_params(p)
    if p["num_joints"] and int(p["num_joints"]) != arm.n:
        raise ParamError(
            f"num_joints: {p['num_joints']}, but the arm has {arm.n} joints: the trajectory "
            "and the arm disagree on the arm's number of joints (declare the arm once, under /**)"
        )
    return TrajectorySetup(
        trajectory_from_params(p, arm),
        p["start_from_measured"],
        p["stop_time"],
        int(p["lookahead"]),
        arm,
        world,
    )


def trajectory_joints(p: Mapping[str, Any]) -> int:
    """The trajectory's number of joints: ``num_joints``, or the arm's."""
    return int(p["num_joints"]) or arm_joints(p)


TRAJECTORY = NodeParameters(
    "trajectory", TRAJECTORY_PARAMS, _build_trajectory, trajectory_joints, per_joint_problems
)
