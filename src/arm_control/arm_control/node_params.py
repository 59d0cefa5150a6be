"""The parameter tables of arm_control's nodes (controller, trajectory).

Each is a :class:`~arm_msgs_py.paramspec.NodeParameters`, registered under the
entry-point group ``arm.parameters`` (see setup.py): the node declares exactly
these as ROS parameters, and scenarios are validated against them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from arm_control.control_loop import ControlLoop, LoopOutputs
from arm_control.controller import CONTROL_LAW_PARAMS, Controller
from arm_control.errors import UnknownCoordinate
from arm_control.schedule import ScheduleOutputs, SetpointSchedule
from arm_control.setpoint_buffer import SetpointBuffer
from arm_control.setpoints import SetpointGenerator
from arm_control.state import coordinate_names
from arm_control.trajectories import KINDS, Trajectory
from arm_msgs_py.names import OPERATIONAL
from arm_msgs_py.paramspec import NodeParameters, ParamError, ParamSpec
from arm_sim.node_params import ARM_PARAMS, arm_joints
from arm_sim.world import WORLD_PARAMS, Obstacles

__all__ = [
    "CONTROLLER",
    "CONTROLLER_NODE_OPTIONS",
    "TRAJECTORY",
    "ControllerSetup",
    "TrajectorySetup",
    "apply_options",
    "trajectory_joints",
]

# the controller node's own options (not part of the control law)
CONTROLLER_NODE_OPTIONS = (
    ParamSpec(
        "state_queue_depth",
        "integer",
        1,
        "states queued for the controller: 1 = answer the newest (a controller that falls behind in "
        "real-time mode skips to it), more = answer every state in order",
        low=1,
        high=10000,
        read_only=True,
    ),
    ParamSpec(
        "require_setpoint",
        "bool",
        False,
        "always wait for the setpoint of each state (bringup sets it when it starts a trajectory node); "
        "otherwise wait only while a setpoint publisher exists",
    ),
    ParamSpec(
        "setpoint_timeout",
        "double",
        0.5,
        "wall time to wait for the setpoint of a state before holding the latest one at rest (then it "
        "does not wait again until setpoints come back) [s]",
        low=0.0,
        high=10.0,
    ),
    ParamSpec(
        "state_timeout",
        "double",
        1.0,
        "wall time without a state after which the controller reports the simulator lost [s]",
        low=1e-3,
        high=60.0,
    ),
    ParamSpec(
        "task_errors_every",
        "integer",
        1,
        "publish /arm/task_errors every this many ticks, after the command (1: every tick, so a "
        "recording has the task errors of each state)",
        low=1,
        high=100000,
    ),
    ParamSpec(
        "realtime_priority",
        "integer",
        0,
        "SCHED_FIFO priority of the thread that answers the states (the process's executor), as "
        "ros2_control runs its update thread; bringup --realtime sets it just below the "
        "simulator's.  0 = the normal scheduler.  Without the permission it says so once",
        low=0,
        high=99,
        read_only=True,
    ),
)
OPTION_NAMES = frozenset(s.name for s in CONTROLLER_NODE_OPTIONS)


class ControllerSetup(NamedTuple):
    controller: Controller
    options: dict[str, Any]  # the node options above
    buffer: SetpointBuffer

    def loop(self, out: LoopOutputs, **kwargs) -> ControlLoop:
        """The state/setpoint handshake of this controller, answering into ``out``
        (``kwargs``: ``expected``, ``clock``; see :class:`ControlLoop`)."""
        return ControlLoop(
            self.controller, self.buffer, out, state_timeout=self.options["state_timeout"], **kwargs
        )


def apply_options(loop: ControlLoop, options: dict[str, Any], changes: Mapping[str, Any]) -> None:
    """Node options changed while the loop runs (the node's and the offline loop's one
    way): the waits take effect at once; the rest are the node's own."""
    options.update(changes)
    if "setpoint_timeout" in changes:
        loop.setpoints.timeout = changes["setpoint_timeout"]
    if "state_timeout" in changes:
        loop.state_timeout = changes["state_timeout"]


def _build_controller(p: Mapping[str, Any]) -> ControllerSetup:
    options = {k: p[k] for k in OPTION_NAMES}
    controller = Controller.from_checked({k: v for k, v in p.items() if k not in OPTION_NAMES})
    return ControllerSetup(controller, options, SetpointBuffer(options["setpoint_timeout"]))


CONTROLLER = NodeParameters(
    "controller",
    (*CONTROL_LAW_PARAMS, *CONTROLLER_NODE_OPTIONS),
    _build_controller,
    arm_joints,
)


TRAJECTORY_PARAMS = (
    ParamSpec(
        "coordinates",
        "string_array",
        ["joint1", "joint2", "joint3"],
        "the coordinates the trajectory drives: joint1..N, theta, x, y",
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
    # what a goal is checked against: the arm's reach and the world's obstacles
    *(s for s in ARM_PARAMS if s.name in ("arm.link_lengths", "arm.urdf")),
    *WORLD_PARAMS,
)


class TrajectorySetup(NamedTuple):
    trajectory: Trajectory
    start_from_measured: bool
    stop_time: float  # [s], 0 = never
    lookahead: int  # periods of setpoints kept published ahead

    @property
    def needs_pose(self) -> bool:
        """The start waits for the end-effector pose (x or y start where the arm is)."""
        return self.start_from_measured and any(
            c in OPERATIONAL[1:] for c in self.trajectory.coordinates
        )

    def schedule(self, out: ScheduleOutputs) -> SetpointSchedule:
        """The publishing schedule of this trajectory, publishing into ``out``."""
        return SetpointSchedule(
            SetpointGenerator(self.trajectory, self.start_from_measured),
            out,
            lookahead=self.lookahead,
            stop_time=self.stop_time,
            needs_pose=self.needs_pose,
        )


def trajectory_from_params(p: Mapping[str, Any]) -> Trajectory:
    """The Trajectory of validated trajectory parameters (ParamError with the reason)."""
    coords: Sequence[str] = p["coordinates"]
    known = coordinate_names(trajectory_joints(p))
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
    Obstacles.from_params(p)  # checked here, used for goals
    return TrajectorySetup(
        trajectory_from_params(p), p["start_from_measured"], p["stop_time"], int(p["lookahead"])
    )


def trajectory_joints(p: Mapping[str, Any]) -> int:
    """The trajectory's number of joints: ``num_joints``, or the arm's."""
    return int(p["num_joints"]) or arm_joints(p)


TRAJECTORY = NodeParameters("trajectory", TRAJECTORY_PARAMS, _build_trajectory, trajectory_joints)
