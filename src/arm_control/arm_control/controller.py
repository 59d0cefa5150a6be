"""The controller core: the control-law parameters, the task stack built from them,
and the references each task tracks.

Shared by the controller node and the offline runner, so both compute the same
torque from the same state and setpoint.

The parameter table :data:`CONTROL_LAW_PARAMS` is derived from the task
registry (:data:`arm_control.tasks.TASKS`): the arm model, ``task_stack``, each
task's own parameters, the singularity threshold and the world's obstacles.

References: each tick a task takes its reference from the setpoint (a
:class:`~arm_msgs_py.reference.Reference`).  When the setpoint does not name the
task's coordinates (the trajectory node is missing, or the stack was just
switched to a task the trajectory does not drive), the task holds the value it
had when it first lacked one, at zero velocity: a switch or a lost setpoint
never makes the arm jump towards a stale reference.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from arm_control.errors import StackError
from arm_control.limits import limit_torque
from arm_control.observer import MomentumObserver
from arm_control.stack import StackResult, TaskStack
from arm_control.state import ControlState
from arm_control.tasks import TASKS, Task, task_class
from arm_msgs_py.paramspec import ParamError, ParamSpec, check_params
from arm_msgs_py.reference import Reference
from arm_sim.arm_params import ARM_PARAMS, TORQUE_LIMITS, arm_from_params, torque_limits
from arm_sim.kernels import all_finite
from arm_sim.model import safe_torque
from arm_sim.robot_model import RobotModel
from arm_sim.world import WORLD_PARAMS, Obstacles

__all__ = [
    "CONTROL_LAW_PARAMS",
    "ControlOutput",
    "Controller",
    "build_stack",
    "build_task",
    "control_law_params",
]


def control_law_params() -> tuple[ParamSpec, ...]:
    """The control law's parameter table, derived from the task registry."""
    return (
        *ARM_PARAMS,
        ParamSpec(
            "task_stack",
            "string_array",
            ["joint"],
            f"tasks in priority order, highest first; known: {sorted(TASKS)}",
        ),
        *(spec for cls in TASKS.values() for spec in cls.parameters()),
        TORQUE_LIMITS,
        ParamSpec(
            "disturbance_observer.enabled",
            "bool",
            False,
            "estimate the joint torque the model does not know (friction, stiction) with the "
            "generalized-momentum observer and subtract it from the command",
        ),
        ParamSpec(
            "disturbance_observer.gain",
            "double",
            50.0,
            "bandwidth K_O of the disturbance observer [1/s]: its estimate follows the "
            "disturbance through a first-order lag of time constant 1/K_O",
            low=1e-3,
            high=1e3,
        ),
        ParamSpec(
            "fallback_damping",
            "double",
            2.0,
            "joint damping D of the fallback torque g(q) - D qd, commanded when the stack "
            "cannot be evaluated for a state [N m s/rad]",
            low=0.0,
            high=1e4,
        ),
        ParamSpec(
            "singularity_threshold",
            "double",
            1e-3,
            "eigenvalue of J A^-1 J^T [1/kg] below which Lambda is damped",
            low=1e-12,
            high=1e3,
        ),
        *WORLD_PARAMS,
    )


CONTROL_LAW_PARAMS = control_law_params()


def read_only_names() -> frozenset[str]:
    """The control-law parameters that cannot change while the controller runs."""
    return frozenset(s.name for s in control_law_params() if s.read_only)


def build_task(name: str, p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> Task:
    """The registered task ``name`` configured from validated parameters for ``arm``."""
    return task_class(name).from_params(p, arm, world)


def build_stack(p: Mapping[str, Any], arm: RobotModel, world: Obstacles) -> TaskStack:
    """The task stack of validated control-law parameters.  Every registered task is
    built, so every configured value is checked, not only those of the tasks in the
    stack (a task that needs obstacles is skipped when the world has none)."""
    names = list(p["task_stack"])
    if not names:
        raise ParamError("task_stack: the stack needs at least one task")
    for name in names:
        task_class(name)  # UnknownTask with the known names
    for name, cls in TASKS.items():
        if name not in names and cls.available(p, arm, world):
            build_task(name, p, arm, world)
    return TaskStack([build_task(t, p, arm, world) for t in names], p["singularity_threshold"])


def _copy(a: np.ndarray | None) -> np.ndarray | None:
    return None if a is None else a.copy()


class ControlOutput(NamedTuple):
    tau: np.ndarray  # (N,) commanded torque [N m]
    result: StackResult | None  # None when the fallback torque was commanded
    state: ControlState
    held: tuple[str, ...]  # tasks whose reference is being held
    fallback: str | None = None  # why the stack could not be evaluated, if it could not
    # the factor each level's torque got to stay within torque_limits (None: no limits)
    level_scales: np.ndarray | None = None
    # the disturbance observer's estimate r, subtracted from the command (None: off)
    disturbance: np.ndarray | None = None


class Controller:
    """Computes the torque of a task stack for one state and setpoint.

    Build it with :meth:`from_params` (ROS-style dotted parameters, validated);
    :meth:`reconfigure` swaps the stack atomically: either the whole new
    configuration is valid and takes effect on the next tick, or nothing changes.
    """

    def __init__(
        self,
        arm: RobotModel,
        stack: TaskStack,
        params: Mapping[str, Any] | None = None,
        world: Obstacles | None = None,
    ) -> None:
        self.arm = arm
        self.stack = stack
        self.params = self.check(params or {}, strict=False)  # every default from the table
        self.world = world if world is not None else Obstacles.from_params({})
        self._holds: dict[str, Reference] = {}
        self._ws = ControlState.workspace(arm)
        self._limits = torque_limits(self.params, arm.n, arm)
        self._observer = self._new_observer(self.params)
        self._last_tau: np.ndarray | None = None

    def _new_observer(self, p: Mapping[str, Any]) -> MomentumObserver | None:
        if not p["disturbance_observer.enabled"]:
            return None
        return MomentumObserver(self.arm, p["disturbance_observer.gain"])

    @staticmethod
    def check(values: Mapping[str, Any], strict: bool = True) -> dict[str, Any]:
        """The control-law parameters of ``values`` (other names are left to the caller
        unless ``strict``), defaults filled in, each validated."""
        specs = control_law_params()
        if not strict:
            names = {s.name for s in specs}
            values = {k: v for k, v in values.items() if k in names}
        return check_params(specs, values, strict)

    @classmethod
    def from_params(cls, values: Mapping[str, Any], strict: bool = True) -> Controller:
        return cls.from_checked(cls.check(values, strict))

    @classmethod
    def from_checked(cls, p: Mapping[str, Any]) -> Controller:
        """From values :meth:`check` returned (every control-law parameter, validated)."""
        arm = arm_from_params(p)
        world = Obstacles.from_params(p)
        return cls(arm, build_stack(p, arm, world), p, world)

    def reconfigure(self, changes: Mapping[str, Any]) -> None:
        """Apply parameter changes atomically (ParamError leaves everything as it was)."""
        self.commit(self.prepare(changes))

    def prepare(self, changes: Mapping[str, Any]) -> tuple:
        """Check parameter changes and build what they make (the new stack), without
        touching the running controller: ParamError with the reason.  :meth:`commit`
        then swaps it in, in no time (a loop on another thread takes it under its lock
        between two ticks)."""
        fixed = sorted(k for k in changes if k in read_only_names())
        if fixed:
            raise ParamError(
                f"{fixed}: read-only, fixed for a run (the arm model and the world's obstacles)"
            )
        p = self.check({**self.params, **changes})
        stack = build_stack(p, self.arm, self.world)
        limits = torque_limits(p, self.arm.n, self.arm)
        obs = self._observer
        if not p["disturbance_observer.enabled"]:
            obs = None
        elif obs is None:
            obs = self._new_observer(p)
        return p, stack, limits, obs

    def commit(self, prepared: tuple) -> None:
        """Swap in what :meth:`prepare` built."""
        p, stack, limits, obs = prepared
        if obs is not None and obs is self._observer:
            obs.gain = float(p["disturbance_observer.gain"])
        self.params = p
        self._limits = limits
        self._observer = obs
        if stack.names != self.stack.names:
            self._holds.clear()
        else:  # keep holds of tasks that are still there
            self._holds = {k: v for k, v in self._holds.items() if k in stack.names}
        self.stack = stack

    def warm_up(self) -> None:
        """Compile (or load from the cache) every kernel of a tick now, on a scratch copy
        of this controller, so that the first real tick is not the one that pays for it."""
        scratch = Controller(self.arm, self.stack, self.params, self.world)  # its own holds
        n = self.arm.n
        out = scratch.update(0.0, np.full(n, 0.1), np.zeros(n), None)
        observer = MomentumObserver(self.arm, 1.0)  # so that switching it on costs no compile
        observer.update(0.0, out.state.terms, None)
        observer.update(1e-3, out.state.terms, out.tau)
        if out.result is not None:
            out.result.columns()
            out.result.levels  # noqa: B018 - builds the level results

    def update(self, t: float, q, qd, setpoint: Reference | None = None) -> ControlOutput:
        """Torque for state (q, qd) at time t, tracking ``setpoint`` where it applies.

        ``tau`` is new each call and always finite (the fallback torque where the stack
        cannot be evaluated); ``state`` and ``result`` read workspaces that the next call
        overwrites (read or copy them before it).
        """
        state = ControlState.compute(self.arm, t, q, qd, self._ws)
        refs: dict[str, Reference] = {}
        held = ()
        holds = self._holds
        for task in self.stack.tasks:
            ref = task.reference(setpoint)
            if ref is None:
                ref = holds.get(task.name)
                if ref is None:
                    ref = holds[task.name] = task.hold_reference(state)
                held += (task.name,)
            elif holds:
                holds.pop(task.name, None)
            refs[task.name] = ref
        r = None
        if self._observer is not None:
            r = self._observer.update(float(t), state.terms, self._last_tau)
        try:
            result = self.stack.compute(state, refs)
            if not all_finite(result.tau):
                raise StackError(f"non-finite torque {result.tau.tolist()}")
        except (StackError, np.linalg.LinAlgError, FloatingPointError, ZeroDivisionError) as exc:
            tau = self.fallback_torque(state)
            if self._limits is not None:
                tau = np.clip(tau, -self._limits, self._limits)
            self._last_tau = tau
            return ControlOutput(tau, None, state, held, str(exc), None, _copy(r))
        if self._limits is None:
            tau = result.tau if r is None else result.tau - r
            self._last_tau = tau
            return ControlOutput(tau, result, state, held, None, None, _copy(r))
        base = state.terms.b if r is None else state.terms.b - r
        lim = limit_torque(base, result.level_torques, self._limits)
        self._last_tau = lim.tau
        return ControlOutput(lim.tau, result, state, held, None, lim.scales, _copy(r))

    def fallback_torque(self, state: ControlState) -> np.ndarray:
        """``g(q) - D qd``: gravity compensation and joint damping from the model, what the
        controller commands when the stack cannot be evaluated (``fallback_damping`` D)."""
        return safe_torque(state.terms.gravity, state.qd, self.params["fallback_damping"])
