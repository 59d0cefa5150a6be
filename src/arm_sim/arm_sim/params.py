"""Parameter specifications shared by the core and the nodes (pure Python).

Every parameter is declared once, here or in ``arm_control.config``, with its
type, default, description, unit and range.  Nodes turn a :class:`ParamSpec`
into a ROS ``ParameterDescriptor``; the core validates a flat mapping of dotted
names (as a ROS parameter file or ``ros2 param set`` gives them) against the
same specs, so a value is accepted or rejected with the same reason everywhere.

Also here: the arm, friction and simulator parameters and the constructors
that build a :class:`PlanarArm` and :class:`ArmPhysics` from them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from arm_sim.model import PlanarArm
from arm_sim.physics import ArmPhysics, Friction

__all__ = [
    "ARM_PARAMS",
    "SIMULATOR_PARAMS",
    "ParamError",
    "ParamSpec",
    "arm_from_params",
    "check_params",
    "defaults",
    "physics_from_params",
]

TYPES = (
    "bool",
    "integer",
    "double",
    "string",
    "bool_array",
    "integer_array",
    "double_array",
    "string_array",
)


class ParamError(ValueError):
    """A parameter value is invalid; the message names the parameter and says why."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``name`` (dotted), ``type`` (one of TYPES), ``default``,
    ``description`` (with its unit), optional inclusive ``low``/``high`` bounds
    (for arrays: every element), ``choices`` for strings, ``read_only``."""

    name: str
    type: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    def check(self, value: Any) -> Any:
        """The value converted to this type, or ParamError naming the parameter."""
        t = self.type
        name = self.name
        if t.endswith("_array"):
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
                raise ParamError(f"{name}: expected a list ({t}), got {value!r}")
            items = [
                self._scalar(t[: -len("_array")], v, f"{name}[{i}]") for i, v in enumerate(value)
            ]
            return items
        return self._scalar(t, value, name)

    def _scalar(self, t: str, v: Any, name: str) -> Any:
        if t == "bool":
            if not isinstance(v, (bool, np.bool_)):
                raise ParamError(f"{name}: expected true or false, got {v!r}")
            return bool(v)
        if t == "string":
            if not isinstance(v, str):
                raise ParamError(f"{name}: expected a string, got {v!r}")
            if self.choices is not None and v not in self.choices:
                raise ParamError(f"{name}: must be one of {list(self.choices)}, got {v!r}")
            return v
        if isinstance(v, (bool, np.bool_)) or not isinstance(
            v, (int, float, np.integer, np.floating)
        ):
            raise ParamError(f"{name}: expected a number, got {v!r}")
        if t == "integer":
            if float(v) != int(v):
                raise ParamError(f"{name}: expected an integer, got {v!r}")
            x = int(v)
        else:
            x = float(v)
            if not math.isfinite(x):
                raise ParamError(f"{name}: must be finite, got {v!r}")
        if self.low is not None and x < self.low:
            raise ParamError(f"{name}: must be >= {self.low:g}, got {v!r}")
        if self.high is not None and x > self.high:
            raise ParamError(f"{name}: must be <= {self.high:g}, got {v!r}")
        return x


def defaults(specs: tuple[ParamSpec, ...]) -> dict[str, Any]:
    return {s.name: s.default for s in specs}


def check_params(
    specs: tuple[ParamSpec, ...], values: Mapping[str, Any], strict: bool = True
) -> dict[str, Any]:
    """Defaults overridden by ``values``, each checked against its spec.

    With ``strict``, a name that no spec declares is an error (a mistyped field
    in a scenario file must not be silently ignored).
    """
    by_name = {s.name: s for s in specs}
    if strict:
        unknown = sorted(k for k in values if k not in by_name and k != "use_sim_time")
        if unknown:
            raise ParamError(f"unknown parameter(s) {unknown}; known: {sorted(by_name)}")
    out = defaults(specs)
    for k, v in values.items():
        if k in by_name:
            out[k] = by_name[k].check(v)
    return out


# The seed's arm: three 1 m uniform rods of 1 kg (I = m l^2 / 12 about the centre).
ARM_PARAMS = (
    ParamSpec(
        "arm.link_lengths",
        "double_array",
        [1.0, 1.0, 1.0],
        "link lengths l_i [m], > 0",
        low=1e-6,
        read_only=True,
    ),
    ParamSpec(
        "arm.link_masses",
        "double_array",
        [1.0, 1.0, 1.0],
        "link masses m_i [kg], > 0",
        low=1e-9,
        read_only=True,
    ),
    ParamSpec(
        "arm.com_fractions",
        "double_array",
        [0.5, 0.5, 0.5],
        "centre of mass of link i at com_fraction_i * l_i along the link [-], in [0, 1]",
        low=0.0,
        high=1.0,
        read_only=True,
    ),
    ParamSpec(
        "arm.link_inertias",
        "double_array",
        [1.0 / 12.0] * 3,
        "rotational inertia of link i about its centre of mass [kg m^2], >= 0",
        low=0.0,
        read_only=True,
    ),
    ParamSpec(
        "arm.gravity",
        "double",
        9.81,
        "gravity along -y [m/s^2]",
        low=0.0,
        high=100.0,
        read_only=True,
    ),
)


def arm_from_params(p: Mapping[str, Any]) -> PlanarArm:
    """The PlanarArm of the ``arm.*`` parameters; ParamError if they do not fit together."""
    try:
        return PlanarArm(
            p["arm.link_lengths"],
            p["arm.link_masses"],
            p["arm.com_fractions"],
            p["arm.link_inertias"],
            p["arm.gravity"],
        )
    except ValueError as exc:
        raise ParamError(f"arm.{exc}") from exc


SIMULATOR_PARAMS = (
    *ARM_PARAMS,
    ParamSpec(
        "friction.viscous",
        "double_array",
        [0.0, 0.0, 0.0],
        "viscous friction F_v per joint [N m s/rad]",
        low=0.0,
        read_only=True,
    ),
    ParamSpec(
        "friction.coulomb",
        "double_array",
        [0.0, 0.0, 0.0],
        "Coulomb friction F_c per joint [N m]",
        low=0.0,
        read_only=True,
    ),
    ParamSpec(
        "friction.static",
        "double_array",
        [],
        "static (break-away) friction F_s >= F_c per joint [N m]; [] = coulomb",
        low=0.0,
        read_only=True,
    ),
    ParamSpec(
        "friction.stribeck_velocity",
        "double",
        0.1,
        "Stribeck velocity v_s [rad/s]",
        low=1e-6,
        read_only=True,
    ),
    ParamSpec(
        "friction.stiction_velocity",
        "double",
        0.02,
        "width of the smooth stiction region v_eps [rad/s]",
        low=1e-6,
        read_only=True,
    ),
    ParamSpec(
        "torque_limits",
        "double_array",
        [],
        "actuator torque limit per joint [N m]; [] = unlimited",
        low=1e-9,
        read_only=True,
    ),
    ParamSpec(
        "initial_positions", "double_array", [0.0, 0.0, 0.0], "q at t = 0 [rad]", read_only=True
    ),
    ParamSpec(
        "initial_velocities", "double_array", [], "qd at t = 0 [rad/s]; [] = zeros", read_only=True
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
        "mode",
        "string",
        "lockstep",
        "lockstep: wait for the command of each state (deterministic, as fast as the graph allows); "
        "realtime: step on the wall clock with the latest command held",
        choices=("lockstep", "realtime"),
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
        "marker_every",
        "integer",
        10,
        "publish /arm/markers every this many ticks",
        low=1,
        high=100000,
    ),
    ParamSpec(
        "path_length",
        "integer",
        200,
        "end-effector path points drawn in /arm/markers",
        low=0,
        high=100000,
    ),
)


def physics_from_params(p: Mapping[str, Any]) -> tuple[ArmPhysics, np.ndarray, np.ndarray]:
    """``(physics, q0, qd0)`` from the simulator parameters."""
    arm = arm_from_params(p)
    n = arm.n
    try:
        friction = Friction.create(
            n,
            viscous=p["friction.viscous"],
            coulomb=p["friction.coulomb"],
            static=p["friction.static"] or None,
            stribeck_velocity=p["friction.stribeck_velocity"],
            stiction_velocity=p["friction.stiction_velocity"],
        )
        physics = ArmPhysics(
            arm,
            friction,
            torque_limits=p["torque_limits"] or None,
            dt=p["control_period"],
            substeps=int(p["substeps"]),
        )
    except ValueError as exc:
        raise ParamError(str(exc)) from exc
    q0 = np.asarray(p["initial_positions"], dtype=float)
    qd0 = np.asarray(p["initial_velocities"] or [0.0] * n, dtype=float)
    if q0.shape != (n,):
        raise ParamError(f"initial_positions: expected {n} values for {n} links, got {q0.size}")
    if qd0.shape != (n,):
        raise ParamError(f"initial_velocities: expected {n} values (or []), got {qd0.size}")
    return physics, q0, qd0
