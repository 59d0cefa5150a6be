"""Tasks of the stack and their registry (adding a task: one file, one line here, its tests)."""

from __future__ import annotations

from arm_control.tasks.base import GAIN_MAX, Reference, Task, TaskTerms, check_gain
from arm_control.tasks.joint import JointTask
from arm_control.tasks.obstacle import ObstacleAvoidanceTask
from arm_control.tasks.operational import OPERATIONAL_COORDINATES, OperationalTask, OrientationTask
from arm_control.tasks.posture import JointPostureTask

TASK_TYPES: dict[str, type[Task]] = {
    JointTask.name: JointTask,
    OperationalTask.name: OperationalTask,
    OrientationTask.name: OrientationTask,
    JointPostureTask.name: JointPostureTask,
    ObstacleAvoidanceTask.name: ObstacleAvoidanceTask,
}

__all__ = [
    "GAIN_MAX",
    "OPERATIONAL_COORDINATES",
    "TASK_TYPES",
    "JointPostureTask",
    "JointTask",
    "ObstacleAvoidanceTask",
    "OperationalTask",
    "OrientationTask",
    "Reference",
    "Task",
    "TaskTerms",
    "check_gain",
]
