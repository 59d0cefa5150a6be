"""The controller core: a task stack, its references and their hold logic.

Shared by the controller node and the offline runner, so both compute the same
torque from the same state and setpoint.

References: each tick a task takes its reference from the latest setpoint
(``{coordinate: (position, velocity, acceleration)}``).  When the setpoint does
not name the task's coordinates (the trajectory node is missing, or the stack
was just switched to a task the trajectory does not drive), the task holds the
value it had when it first lacked one, at zero velocity: a switch or a lost
setpoint never makes the arm jump towards a stale reference.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from arm_control.config import build_stack, check_controller_params
from arm_control.stack import StackResult, TaskStack
from arm_control.state import ControlState
from arm_control.tasks import Reference
from arm_sim.model import PlanarArm
from arm_sim.params import arm_from_params

__all__ = ["ControlOutput", "Controller", "SetpointDict"]

SetpointDict = Mapping[str, tuple[float, float, float]]


class ControlOutput(NamedTuple):
    tau: np.ndarray  # (N,) commanded torque [N m]
    result: StackResult
    state: ControlState
    held: tuple[str, ...]  # tasks whose reference is being held


class Controller:
    """Computes the torque of a task stack for one state and setpoint.

    Build it with :meth:`from_params` (ROS-style dotted parameters, validated);
    :meth:`reconfigure` swaps the stack atomically: either the whole new
    configuration is valid and takes effect on the next tick, or nothing changes.
    """

    def __init__(
        self, arm: PlanarArm, stack: TaskStack, params: Mapping[str, Any] | None = None
    ) -> None:
        self.arm = arm
        self.stack = stack
        self.params = dict(params or {})
        self._holds: dict[str, Reference] = {}

    @classmethod
    def from_params(cls, values: Mapping[str, Any], strict: bool = True) -> Controller:
        p = check_controller_params(values, strict)
        arm = arm_from_params(p)
        return cls(arm, build_stack(p, arm), p)

    def reconfigure(self, changes: Mapping[str, Any]) -> None:
        """Apply parameter changes atomically (ConfigError leaves everything as it was)."""
        merged = {**self.params, **changes}
        p = check_controller_params(merged)
        stack = build_stack(p, self.arm)
        self.params = p
        if stack.names != self.stack.names:
            self._holds.clear()
        else:  # keep holds of tasks that are still there
            self._holds = {k: v for k, v in self._holds.items() if k in stack.names}
        self.stack = stack

    def update(self, t: float, q, qd, setpoint: SetpointDict | None = None) -> ControlOutput:
        """Torque for state (q, qd) at time t, tracking ``setpoint`` where it applies."""
        state = ControlState.compute(self.arm, t, q, qd)
        refs: dict[str, Reference] = {}
        held = []
        for task in self.stack.tasks:
            ref = task.reference(state, setpoint) if setpoint else None
            if ref is None:
                ref = self._holds.get(task.name)
                if ref is None:
                    ref = self._holds[task.name] = task.hold_reference(state)
                held.append(task.name)
            else:
                self._holds.pop(task.name, None)
            refs[task.name] = ref
        result = self.stack.compute(state, refs)
        return ControlOutput(result.tau, result, state, tuple(held))
