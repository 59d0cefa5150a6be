"""Controller and trajectory parameters, and building the core objects from them.

The parameter names are the ROS parameter names of the ``controller`` and
``trajectory`` nodes (dotted); the scenario files use the same names.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from arm_control.errors import ConfigError, UnknownCoordinate, UnknownTask
from arm_control.stack import TaskStack
from arm_control.state import coordinate_names
from arm_control.tasks import (
    GAIN_MAX,
    OPERATIONAL_COORDINATES,
    TASK_TYPES,
    JointPostureTask,
    JointTask,
    ObstacleAvoidanceTask,
    OperationalTask,
    OrientationTask,
    Task,
)
from arm_control.trajectories import KINDS, Trajectory
from arm_sim.model import PlanarArm
from arm_sim.params import ARM_PARAMS, ParamError, ParamSpec, check_params

__all__ = [
    "CONTROLLER_NODE_OPTIONS",
    "CONTROLLER_PARAMS",
    "TRAJECTORY_PARAMS",
    "build_stack",
    "build_task",
    "check_controller_params",
    "trajectory_from_params",
]


def _gains(task: str, kp: float, kd: float, what: str) -> tuple[ParamSpec, ParamSpec]:
    return (
        ParamSpec(
            f"tasks.{task}.kp",
            "double",
            kp,
            f"{what}: stiffness kp [1/s^2]",
            low=0.0,
            high=GAIN_MAX,
        ),
        ParamSpec(
            f"tasks.{task}.kd", "double", kd, f"{what}: damping kd [1/s]", low=0.0, high=GAIN_MAX
        ),
    )


CONTROLLER_PARAMS = (
    *ARM_PARAMS,
    ParamSpec(
        "task_stack",
        "string_array",
        ["joint"],
        f"tasks in priority order, highest first; known: {sorted(TASK_TYPES)}",
    ),
    *_gains("joint", 100.0, 20.0, "joint trajectory tracking"),
    *_gains("operational", 100.0, 20.0, "end-effector tracking"),
    ParamSpec(
        "tasks.operational.coordinates",
        "string_array",
        list(OPERATIONAL_COORDINATES),
        "which end-effector coordinates the operational task controls (theta, x, y)",
    ),
    *_gains("orientation", 100.0, 20.0, "end-effector angle"),
    *_gains("posture", 25.0, 10.0, "joint posture"),
    ParamSpec(
        "tasks.posture.target", "double_array", [], "posture target per joint [rad]; [] = zeros"
    ),
    *_gains("obstacle", 200.0, 30.0, "obstacle repulsion"),
    ParamSpec(
        "tasks.obstacle.activation_margin",
        "double",
        0.1,
        "the repulsion acts within safety_distance + margin and is fully on at half the margin [m]",
        low=1e-4,
        high=10.0,
    ),
    ParamSpec(
        "obstacles.segments",
        "double_array",
        [],
        "obstacle segments, flat: x1 y1 x2 y2 per segment [m]",
    ),
    ParamSpec(
        "obstacles.safety_distance",
        "double",
        0.1,
        "beta: the end effector stays at least this far from every obstacle [m]",
        low=1e-4,
        high=10.0,
    ),
    ParamSpec(
        "obstacles.infinite_lines",
        "bool",
        False,
        "treat each segment as the infinite line through it (the seed's form)",
    ),
    ParamSpec(
        "singularity_threshold",
        "double",
        1e-3,
        "eigenvalue of J A^-1 J^T [1/kg] below which Lambda is damped",
        low=1e-12,
        high=1e3,
    ),
)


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
        "wall time to wait for the setpoint of a state before holding the latest one (then it does not "
        "wait again until setpoints come back) [s]",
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
)


def check_controller_params(values: Mapping[str, Any], strict: bool = True) -> dict[str, Any]:
    """Defaults overridden by ``values``, each validated (ConfigError with the reason).

    The node's own options are accepted (a scenario's controller section may set
    them) and left out of the result, which holds the control-law parameters only.
    """
    try:
        checked = check_params((*CONTROLLER_PARAMS, *CONTROLLER_NODE_OPTIONS), values, strict)
    except ParamError as exc:
        raise ConfigError(str(exc)) from exc
    for spec in CONTROLLER_NODE_OPTIONS:
        checked.pop(spec.name)
    return checked


def build_task(name: str, p: Mapping[str, Any], n: int) -> Task:
    """The task ``name`` configured from the (validated) controller parameters."""
    if name not in TASK_TYPES:
        raise UnknownTask(f"task_stack: unknown task {name!r}; known tasks: {sorted(TASK_TYPES)}")
    kp, kd = p[f"tasks.{name}.kp"], p[f"tasks.{name}.kd"]
    if name == JointTask.name:
        return JointTask(n, kp, kd)
    if name == JointPostureTask.name:
        return JointPostureTask(n, kp, kd, p["tasks.posture.target"])
    if name == OrientationTask.name:
        return OrientationTask(kp, kd)
    if name == OperationalTask.name:
        return OperationalTask(kp, kd, p["tasks.operational.coordinates"])
    if not p["obstacles.segments"]:
        raise ConfigError(
            "task_stack: the obstacle task needs obstacles.segments (x1 y1 x2 y2 per segment)"
        )
    return ObstacleAvoidanceTask(
        kp,
        kd,
        p["obstacles.segments"],
        p["obstacles.safety_distance"],
        p["tasks.obstacle.activation_margin"],
        p["obstacles.infinite_lines"],
    )


def build_stack(p: Mapping[str, Any], arm: PlanarArm) -> TaskStack:
    """The task stack of validated controller parameters (all tasks are built, so every
    configured value is checked, not only those of the tasks in the stack)."""
    names = list(p["task_stack"])
    if not names:
        raise ConfigError("task_stack: the stack needs at least one task")
    unknown = [t for t in names if t not in TASK_TYPES]
    if unknown:
        raise UnknownTask(
            f"task_stack: unknown task(s) {unknown}; known tasks: {sorted(TASK_TYPES)}"
        )
    # validate the configuration of the tasks not in the stack as well
    for other in TASK_TYPES:
        if other not in names and not (
            other == ObstacleAvoidanceTask.name and not p["obstacles.segments"]
        ):
            build_task(other, p, arm.n)
    return TaskStack([build_task(t, p, arm.n) for t in names], p["singularity_threshold"])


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
        3,
        "number of arm joints (for checking coordinate names)",
        low=1,
        high=64,
    ),
)


def trajectory_from_params(p: Mapping[str, Any]) -> Trajectory:
    """The Trajectory of validated trajectory parameters (ConfigError with the reason)."""
    coords: Sequence[str] = p["coordinates"]
    known = coordinate_names(int(p["num_joints"]))
    bad = [c for c in coords if c not in known]
    if bad:
        raise UnknownCoordinate(f"coordinates: unknown {bad}; known: {list(known)}")
    m = len(coords)
    times = p["times"]
    flat = p["waypoints"]
    if m == 0 or len(flat) != m * len(times):
        raise ConfigError(
            f"waypoints: expected len(times) * len(coordinates) = {len(times)} * {m} = "
            f"{len(times) * m} numbers, got {len(flat)}"
        )
    vel = p["velocities"]
    if vel and len(vel) != len(flat):
        raise ConfigError(
            f"velocities: expected {len(flat)} numbers like waypoints (or []), got {len(vel)}"
        )

    def rows(values):
        return [list(values[i * m : (i + 1) * m]) for i in range(len(times))]

    try:
        return Trajectory(coords, times, rows(flat), rows(vel) if vel else None, p["kind"])
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
