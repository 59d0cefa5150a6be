"""The tasks of the stack and their registry: :data:`TASKS` is the only list of tasks.

Adding a task is one file here (a :class:`Task` subclass with its parameters and
``from_params``), one line in :data:`TASKS`, and its tests; the controller's
parameter table, the stack builder, the metrics and the plots all ask the
registry.
"""

from __future__ import annotations

from arm_control.errors import UnknownTask
from arm_control.tasks.base import GAIN_MAX, Reference, Task, TaskTerms, check_gain
from arm_control.tasks.joint import JointTask
from arm_control.tasks.joint_limits import JointLimitTask
from arm_control.tasks.obstacle import ObstacleAvoidanceTask
from arm_control.tasks.operational import OPERATIONAL_COORDINATES, OperationalTask, OrientationTask
from arm_control.tasks.posture import JointPostureTask

# name -> class, in the order the parameters are listed
TASKS: dict[str, type[Task]] = {
    cls.name: cls
    for cls in (
        JointTask,
        OperationalTask,
        OrientationTask,
        JointPostureTask,
        ObstacleAvoidanceTask,
        JointLimitTask,
    )
}


def task_class(name: str) -> type[Task]:
    """The registered task class ``name``, or UnknownTask listing the known ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise UnknownTask(
            f"task_stack: unknown task {name!r}; known tasks: {sorted(TASKS)}"
        ) from None


__all__ = [
    "GAIN_MAX",
    "OPERATIONAL_COORDINATES",
    "TASKS",
    "JointLimitTask",
    "JointPostureTask",
    "JointTask",
    "ObstacleAvoidanceTask",
    "OperationalTask",
    "OrientationTask",
    "Reference",
    "Task",
    "TaskTerms",
    "check_gain",
    "task_class",
]
