"""Joint friction, actuator limits and a fixed-step integrator for a robot model (arm_sim.robot_model).

The equations of motion integrated here are

    A(q) qdd + b(q, qd) + tau_f(qd) = sat(tau_cmd)

with the joint friction (per joint, a smooth Stribeck model)

    tau_f(v) = (F_c + (F_s - F_c) exp(-(v / v_s)^2)) tanh(v / v_eps) + F_v v

(``F_v`` viscous [N m s/rad], ``F_c`` Coulomb [N m], ``F_s`` >= ``F_c`` static
break-away [N m], ``v_s`` Stribeck velocity [rad/s], ``v_eps`` the width of the
smooth stiction region [rad/s]).  Friction always dissipates: ``tau_f(v) v >= 0``.
The break-away peak is what makes the assignment's "dip in the torques at initial
motion" appear.  ``sat`` clips each commanded torque to ``[-limit, limit]``.

:class:`ArmPhysics` holds the state and advances it one control period at a
time with classic RK4 sub-steps, the commanded torque held over the period
(zero-order hold, as an actuator driven by a digital controller sees it).
The integration itself is the compiled core's (:func:`arm_sim.kernels.rk4_step`).
Only numpy, numba (through the kernels) and the standard library are imported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from arm_sim import kernels
from arm_sim.model import check_vector
from arm_sim.robot_model import RobotModel

__all__ = [
    "NO_CONTACT",
    "STICTION_VELOCITY",
    "STRIBECK_VELOCITY",
    "ArmPhysics",
    "Contacts",
    "Friction",
    "PhysicsState",
]

STRIBECK_VELOCITY = 0.1  # v_s [rad/s], the default
STICTION_VELOCITY = 0.02  # v_eps [rad/s], the default


@dataclass(frozen=True)
class Friction:
    """Per-joint friction coefficients (see the module docstring for the model)."""

    viscous: tuple[float, ...]  # F_v [N m s/rad]
    coulomb: tuple[float, ...]  # F_c [N m]
    static: tuple[float, ...]  # F_s [N m], >= coulomb
    stribeck_velocity: float = STRIBECK_VELOCITY  # v_s [rad/s]
    stiction_velocity: float = STICTION_VELOCITY  # v_eps [rad/s]

    @classmethod
    def create(
        cls,
        n: int,
        viscous: Sequence[float] | float = 0.0,
        coulomb: Sequence[float] | float = 0.0,
        static: Sequence[float] | float | None = None,
        stribeck_velocity: float = STRIBECK_VELOCITY,
        stiction_velocity: float = STICTION_VELOCITY,
    ) -> Friction:
        """Validated friction for ``n`` joints; scalars apply to every joint."""

        def per_joint(name, v):
            arr = np.full(n, float(v)) if np.isscalar(v) else check_vector(f"friction.{name}", v, n)
            if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
                raise ValueError(f"friction.{name}: must be finite and >= 0, got {arr.tolist()}")
            return tuple(arr.tolist())

        fv = per_joint("viscous", viscous)
        fc = per_joint("coulomb", coulomb)
        fs = fc if static is None else per_joint("static", static)
        if any(s < c for s, c in zip(fs, fc)):
            raise ValueError(f"friction.static: must be >= coulomb {list(fc)}, got {list(fs)}")
        for name, v in (
            ("stribeck_velocity", stribeck_velocity),
            ("stiction_velocity", stiction_velocity),
        ):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"friction.{name}: must be a finite number > 0, got {v!r}")
        return cls(fv, fc, fs, float(stribeck_velocity), float(stiction_velocity))

    def array(self) -> np.ndarray:
        """``(3, N)`` rows ``F_v, F_c, F_s``: the compiled core's view."""
        return np.array([self.viscous, self.coulomb, self.static], dtype=float)

    def torques(self, qd) -> np.ndarray:
        """``(N,)`` friction torques ``tau_f(qd)`` [N m] (they oppose motion)."""
        v = check_vector("qd", qd, len(self.viscous))
        out = np.empty(v.shape[0])
        kernels.friction_torques(
            self.array(), self.stribeck_velocity, self.stiction_velocity, v, out
        )
        return out


class Contacts(NamedTuple):
    """The arm's contacts with the obstacles at the end of a step, in the world frame:
    points ``(k, 2)`` [m], the forces the obstacles exert on the arm there ``(k, 2)`` [N],
    the normal part of each ``(k,)`` [N], and the link of each ``(k,)`` (0-based)."""

    points: np.ndarray
    forces: np.ndarray
    normal: np.ndarray
    links: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """``(2,)`` the net contact force on the arm [N]."""
        return self.forces.sum(axis=0) if len(self.forces) else np.zeros(2)


NO_CONTACT = Contacts(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=int))


def _limits(joint_limits, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` arrays of ``n`` [rad] (``-inf``, ``inf`` without limits)."""
    if joint_limits is None:
        lower, upper = np.full(n, -np.inf), np.full(n, np.inf)
    else:
        lower = np.array(joint_limits[0], dtype=float)
        upper = np.array(joint_limits[1], dtype=float)
        if lower.shape != (n,) or upper.shape != (n,) or not np.all(lower < upper):
            raise ValueError(
                f"joint_limits: expected {n} lower and {n} upper limits with lower < upper, "
                f"got {lower.tolist()} and {upper.tolist()}"
            )
    lower.flags.writeable = upper.flags.writeable = False
    return lower, upper


def _read_only(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


class PhysicsState(NamedTuple):
    """State after a step: time [s], q [rad], qd [rad/s], the torque actually applied
    (after saturation) [N m], the friction torque at the end of the step [N m], and
    which joints were saturated."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    tau_applied: np.ndarray
    tau_friction: np.ndarray
    saturated: tuple[bool, ...]


class ArmPhysics:
    """The simulated arm: state, friction, torque limits and an RK4 integrator.

    ``dt`` is the control period [s] over which a commanded torque is held;
    ``substeps`` RK4 steps of ``dt / substeps`` are taken inside it.
    ``torque_limits`` [N m] (one per joint, > 0, ``inf`` allowed) saturate the
    command.  ``joint_limits`` ``(lower, upper)`` [rad] are the plant's hard stops
    (:func:`arm_sim.kernels.joint_stop`: plastic, never adding energy; a state is
    never beyond them); None: unlimited.  ``step`` never integrates a non-finite torque: it
    raises ValueError and leaves the state unchanged.  The native engine has no contacts
    (:attr:`contacts` stays empty: the arm passes through obstacles); the MuJoCo engine
    (:mod:`arm_sim.mujoco_engine`) has them.
    """

    engine = "native"
    contacts = NO_CONTACT
    # whether :attr:`contacts` says what touches the obstacles (the planar MuJoCo engine's;
    # a spatial arm's MuJoCo engine collides with them but does not report the forces)
    reports_contacts = False

    def __init__(
        self,
        arm: RobotModel,
        friction: Friction | None = None,
        torque_limits: Sequence[float] | None = None,
        *,
        dt: float,  # the simulator table's (arm_sim.simulator_params): no second default
        substeps: int,
        joint_limits: tuple[Sequence[float], Sequence[float]] | None = None,
    ) -> None:
        self.arm = arm
        n = arm.n
        self.friction = friction if friction is not None else Friction.create(n)
        if len(self.friction.viscous) != n:
            raise ValueError(f"friction: has {len(self.friction.viscous)} joints, the arm {n}")
        if torque_limits is None:
            limits = np.full(n, np.inf)
        else:
            limits = np.asarray(torque_limits, dtype=float)
            if limits.shape != (n,) or np.any(np.isnan(limits)) or np.any(limits <= 0.0):
                raise ValueError(
                    f"torque_limits: expected {n} values > 0 (inf allowed), got {limits.tolist()}"
                )
        self.torque_limits = limits
        self.torque_limits.flags.writeable = False
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt: must be a finite number > 0 [s], got {dt!r}")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")
        self.dt = float(dt)
        self.substeps = substeps
        self.lower, self.upper = _limits(joint_limits, n)
        self.steps = 0
        self._t0 = 0.0
        # the compiled core's arguments, built once
        f = self.friction
        self._core = (
            self._geometry(),
            arm.gravity,
            f.array(),
            f.stribeck_velocity,
            f.stiction_velocity,
        )
        self._h = self.dt / substeps
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self._tau = np.zeros(n)
        self._sat = np.zeros(n, dtype=np.bool_)
        self._tau_f = np.zeros(n)
        self._cmd = np.zeros(n)

    def _geometry(self):
        """What the compiled integrator takes of the arm (the planar model's link table);
        an engine for another kind of arm overrides it with :meth:`advance`."""
        return self.arm._geom

    # ----------------------------------------------------------------- state
    @property
    def t(self) -> float:
        """Simulation time [s]: ``t0 + steps * dt`` (no accumulated rounding)."""
        return self._t0 + self.steps * self.dt

    @property
    def q(self) -> np.ndarray:
        """The joint angles [rad] (a read-only view; it changes with the next step)."""
        return _read_only(self._q)

    @property
    def qd(self) -> np.ndarray:
        """The joint rates [rad/s] (a read-only view; it changes with the next step)."""
        return _read_only(self._qd)

    def reset(self, q, qd=None, t: float = 0.0) -> PhysicsState:
        """Set the state (qd defaults to zero) and the clock."""
        n = self.arm.n
        q = check_vector("q", q, n)
        outside = np.flatnonzero((q < self.lower) | (q > self.upper))
        if outside.size:
            raise ValueError(
                f"q: joint(s) {outside.tolist()} start beyond their limits "
                f"[{self.lower.tolist()}, {self.upper.tolist()}]: {q.tolist()}"
            )
        self._q[:] = q
        self._qd[:] = 0.0 if qd is None else check_vector("qd", qd, n)
        self._t0 = float(t)
        self.steps = 0
        self._tau[:] = 0.0
        self._sat[:] = False
        geom, g, fric, vs, ve = self._core
        kernels.friction_torques(fric, vs, ve, self._qd, self._tau_f)
        return self.state()

    def state(self) -> PhysicsState:
        """The current state (copies: it stays valid after further steps)."""
        return PhysicsState(
            self.t,
            self._q.copy(),
            self._qd.copy(),
            self._tau.copy(),
            self._tau_f.copy(),
            tuple(self._sat.tolist()),
        )

    def _take(self, tau_cmd) -> np.ndarray:
        """``tau_cmd`` copied into the command buffer (returned), or ValueError with the
        reason for a wrong length; every engine's first step of :meth:`advance`."""
        cmd = self._cmd
        try:
            cmd[:] = tau_cmd
        except (TypeError, ValueError):
            self._command(tau_cmd)  # raises with the reason
            raise
        return cmd

    def _take_saturated(self, tau_cmd, tau: np.ndarray, sat: np.ndarray) -> None:
        """:meth:`_take`, then the command saturated at the torque limits into ``tau``
        (``sat``: which joints were); ValueError for a non-finite value: an engine that
        integrates itself never steps with one."""
        cmd = self._take(tau_cmd)
        if not kernels.saturate(cmd, self.torque_limits, tau, sat):
            raise ValueError(f"tau: values must be finite, got {cmd.tolist()}")

    def _command(self, tau) -> np.ndarray:
        """``tau`` as an (N,) finite array, or ValueError with the reason (nothing is
        clipped into range silently: NaN is a fault, not a torque)."""
        n = self.arm.n
        try:
            values = np.asarray(tau, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"tau: expected {n} numbers, got {tau!r}") from exc
        if values.shape != (n,):
            raise ValueError(f"tau: expected {n} values, got shape {values.shape}")
        if not np.isfinite(values).all():
            raise ValueError(f"tau: values must be finite, got {values.tolist()}")
        return values

    # ------------------------------------------------------------- dynamics
    def step(self, tau_cmd) -> PhysicsState:
        """Advance one control period with ``tau_cmd`` [N m] held (after saturation)."""
        self.advance(tau_cmd)
        return self.state()

    def advance(self, tau_cmd) -> None:
        """:meth:`step` without building the returned state (the per-tick path: read
        :attr:`q`, :attr:`qd`, :attr:`tau_applied`, ... afterwards).

        Raises ValueError for a wrong length or a non-finite torque and
        FloatingPointError if the integration diverged; the state is then unchanged.
        """
        cmd = self._take(tau_cmd)
        geom, g, fric, vs, ve = self._core
        code = kernels.rk4_step(
            geom, g, fric, vs, ve, self.torque_limits, self.lower, self.upper,
            self._q, self._qd, cmd,
            self._h, self.substeps, self._tau, self._sat, self._tau_f,
        )  # fmt: skip
        if code:
            if code == 1:
                raise ValueError(f"tau: values must be finite, got {cmd.tolist()}")
            if code == 3:
                raise np.linalg.LinAlgError("mass matrix is not positive definite")
            raise FloatingPointError(
                "integration diverged (non-finite state); reduce dt or add substeps"
            )
        self.steps += 1

    def write_state(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray | None = None) -> None:
        """Copy the joint angles, rates and (if given) the torque applied over the last
        step into arrays the caller owns (the per-tick path: no views are made)."""
        q[:] = self._q
        qd[:] = self._qd
        if tau is not None:
            tau[:] = self._tau

    @property
    def tau_applied(self) -> np.ndarray:
        """The torque applied over the last step (after saturation) [N m], read-only view."""
        return _read_only(self._tau)

    @property
    def saturated(self) -> np.ndarray:
        """Which joints the last step saturated (a read-only bool view)."""
        return _read_only(self._sat)

    def warm_up(self) -> None:
        """Compile (or load from the cache) the kernels of the per-tick path now, on a
        scratch copy, so that the first real step is not the one that pays for it."""
        scratch = ArmPhysics(
            self.arm, self.friction, self.torque_limits.tolist(),
            dt=self.dt, substeps=self.substeps, joint_limits=(self.lower, self.upper),
        )  # fmt: skip
        scratch.reset(self._q, self._qd)
        scratch.advance(np.zeros(self.arm.n))
        scratch.state()
        X = np.empty(3)
        self.arm.end_effector(scratch.q, X)
        self.arm.joint_positions(scratch.q)
        self.arm.gravity_torques(scratch.q)

    # -------------------------------------------------------------- energy
    def energy(self) -> float:
        """Total mechanical energy ``T + V`` [J] of the current state."""
        return self.arm.kinetic_energy(self._q, self._qd) + self.arm.potential_energy(self._q)
