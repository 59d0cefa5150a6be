"""The controller node's parameter table (:data:`CONTROLLER`): the control law's and the
node's own options, and what it builds (:class:`ControllerSetup`).  Registered under the
entry-point group ``arm.parameters`` (see setup.py): the node declares exactly these as
ROS parameters, and scenarios are validated against them."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

from arm_control.control_loop import ControlLoop, LoopOutputs
from arm_control.controller import CONTROL_LAW_PARAMS, Controller
from arm_control.setpoint_buffer import WAITS, SetpointBuffer
from arm_msgs_py.paramspec import NodeParameters, ParamSpec
from arm_msgs_py.paramtypes import as_flat
from arm_msgs_py.sources import GRAPH_ID, check_graph_id
from arm_sim.arm_params import arm_joints, per_joint_problems

__all__ = [
    "CONTROLLER",
    "CONTROLLER_NODE_OPTIONS",
    "CONTROLLER_OPTIONS",
    "ControllerSetup",
    "OPTION_NAMES",
    "apply_options",
]

# the controller node's own options (not part of the control law)
CONTROLLER_NODE_OPTIONS = (
    GRAPH_ID,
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
        "always wait for the setpoint of each state (bringup sets it when it starts a trajectory "
        "node); otherwise wait only while a setpoint publisher exists",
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
        "setpoint_wait",
        "string",
        "timeout",
        "how long a state waits for its setpoint: timeout = up to setpoint_timeout, then the "
        "latest is held (real time); while_published = as long as a setpoint publisher is there, "
        "however long (lockstep, where sim time runs on the answers: bringup sets it)",
        choices=WAITS,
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
# the node options' own table: its typed, frozen values (CONTROLLER_OPTIONS.Values)
CONTROLLER_OPTIONS = NodeParameters("controller_options", CONTROLLER_NODE_OPTIONS)


class ControllerSetup(NamedTuple):
    controller: Controller
    options: Any  # CONTROLLER_OPTIONS.Values: the node options above, typed and frozen
    buffer: SetpointBuffer

    def loop(self, out: LoopOutputs, **kwargs) -> ControlLoop:
        """The state/setpoint handshake of this controller, answering into ``out``
        (``kwargs``: ``expected``, ``clock``; see :class:`ControlLoop`)."""
        return ControlLoop(
            self.controller, self.buffer, out, state_timeout=self.options.state_timeout, **kwargs
        )


def apply_options(loop: ControlLoop | None, options: Any, changes: Mapping[str, Any]) -> Any:
    """Node options changed while the loop runs (the node's and the offline loop's one
    way): the new options value (frozen: a reader sees the old or the new one); the waits
    take effect at once in ``loop`` (None: not built yet); the rest are the node's own."""
    new = CONTROLLER_OPTIONS.values({**as_flat(options), **changes})
    if loop is not None:
        loop.setpoints.timeout = new.setpoint_timeout
        loop.setpoints.wait = new.setpoint_wait
        loop.state_timeout = new.state_timeout
    return new


def _build_controller(p: Mapping[str, Any]) -> ControllerSetup:
    check_graph_id(p["graph_id"])
    options = CONTROLLER_OPTIONS.values({k: p[k] for k in OPTION_NAMES})
    controller = Controller.from_checked({k: v for k, v in p.items() if k not in OPTION_NAMES})
    buffer = SetpointBuffer(options.setpoint_timeout, options.setpoint_wait)
    return ControllerSetup(controller, options, buffer)


CONTROLLER = NodeParameters(
    "controller",
    (*CONTROL_LAW_PARAMS, *CONTROLLER_NODE_OPTIONS),
    _build_controller,
    arm_joints,
    per_joint_problems,
)
