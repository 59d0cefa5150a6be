"""Joint friction, actuator limits and a fixed-step integrator for a PlanarArm.

The equations of motion integrated here are

    A(q) qdd + b(q, qd) + tau_f(qd) = sat(tau_cmd)

with the joint friction (per joint, a smooth Stribeck model)

    tau_f(v) = (F_c + (F_s - F_c) exp(-(v / v_s)^2)) tanh(v / v_eps) + F_v v

(``F_v`` viscous [N m s/rad], ``F_c`` Coulomb [N m], ``F_s`` >= ``F_c`` static
break-away [N m], ``v_s`` Stribeck velocity [rad/s], ``v_eps`` the width of the
smooth stiction region [rad/s]).  Friction always dissipates: ``tau_f(v) v >= 0``.
The break-away peak is what makes the seed's "dip in the torques at initial
motion" appear.  ``sat`` clips each commanded torque to ``[-limit, limit]``.

:class:`ArmPhysics` holds the state and advances it one control period at a
time with classic RK4 sub-steps, the commanded torque held over the period
(zero-order hold, as an actuator driven by a digital controller sees it).
Only numpy and the standard library are imported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from arm_sim.model import PlanarArm, check_vector

__all__ = ["ArmPhysics", "Friction", "PhysicsState"]


@dataclass(frozen=True)
class Friction:
    """Per-joint friction coefficients (see the module docstring for the model)."""

    viscous: tuple[float, ...]  # F_v [N m s/rad]
    coulomb: tuple[float, ...]  # F_c [N m]
    static: tuple[float, ...]  # F_s [N m], >= coulomb
    stribeck_velocity: float = 0.1  # v_s [rad/s]
    stiction_velocity: float = 0.01  # v_eps [rad/s]

    @classmethod
    def create(
        cls,
        n: int,
        viscous: Sequence[float] | float = 0.0,
        coulomb: Sequence[float] | float = 0.0,
        static: Sequence[float] | float | None = None,
        stribeck_velocity: float = 0.1,
        stiction_velocity: float = 0.01,
    ) -> Friction:
        """Validated friction for ``n`` joints; scalars apply to every joint."""

        def per_joint(name, v):
            arr = np.full(n, float(v)) if np.isscalar(v) else check_vector(name, v, n)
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

    def torques_lists(self, qd: list[float]) -> list[float]:
        out = []
        vs = self.stribeck_velocity
        ve = self.stiction_velocity
        for v, fv, fc, fs in zip(qd, self.viscous, self.coulomb, self.static):
            level = fc + (fs - fc) * math.exp(-((v / vs) ** 2)) if fs != fc else fc
            out.append(level * math.tanh(v / ve) + fv * v)
        return out

    def torques(self, qd) -> np.ndarray:
        """``(N,)`` friction torques ``tau_f(qd)`` [N m] (they oppose motion)."""
        return np.array(self.torques_lists(np.asarray(qd, dtype=float).tolist()))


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
    command.  ``step`` never integrates a non-finite torque: it raises
    ValueError and leaves the state unchanged.
    """

    def __init__(
        self,
        arm: PlanarArm,
        friction: Friction | None = None,
        torque_limits: Sequence[float] | None = None,
        dt: float = 1e-3,
        substeps: int = 2,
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
        self._limits = limits.tolist()
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt: must be a finite number > 0 [s], got {dt!r}")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")
        self.dt = float(dt)
        self.substeps = substeps
        self.steps = 0
        self._t0 = 0.0
        self._q = [0.0] * n
        self._qd = [0.0] * n
        self._tau = [0.0] * n
        self._sat = (False,) * n

    # ----------------------------------------------------------------- state
    @property
    def t(self) -> float:
        """Simulation time [s]: ``t0 + steps * dt`` (no accumulated rounding)."""
        return self._t0 + self.steps * self.dt

    def reset(self, q, qd=None, t: float = 0.0) -> PhysicsState:
        """Set the state (qd defaults to zero) and the clock."""
        n = self.arm.n
        self._q = check_vector("q", q, n).tolist()
        self._qd = [0.0] * n if qd is None else check_vector("qd", qd, n).tolist()
        self._t0 = float(t)
        self.steps = 0
        self._tau = [0.0] * n
        self._sat = (False,) * n
        return self.state()

    def state(self) -> PhysicsState:
        return PhysicsState(
            self.t,
            np.array(self._q),
            np.array(self._qd),
            np.array(self._tau),
            np.array(self.friction.torques_lists(self._qd)),
            self._sat,
        )

    def saturate(self, tau) -> tuple[list[float], tuple[bool, ...]]:
        """Clip a torque command to the actuator limits; report which joints clipped.

        Raises ValueError for a wrong length or a non-finite value (nothing is
        clipped into range silently: NaN is a fault, not a torque).
        """
        n = self.arm.n
        try:
            values = [float(v) for v in tau]
        except (TypeError, ValueError) as exc:
            raise ValueError(f"tau: expected {n} numbers, got {tau!r}") from exc
        if len(values) != n:
            raise ValueError(f"tau: expected {n} values, got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"tau: values must be finite, got {values}")
        out = [min(max(v, -lim), lim) for v, lim in zip(values, self._limits)]
        return out, tuple(o != v for o, v in zip(out, values))

    # ------------------------------------------------------------- dynamics
    def _accel(self, q: list[float], qd: list[float], tau: list[float]) -> list[float]:
        f = self.friction.torques_lists(qd)
        return self.arm.forward_dynamics_lists(q, qd, [t - fi for t, fi in zip(tau, f)])

    def step(self, tau_cmd) -> PhysicsState:
        """Advance one control period with ``tau_cmd`` [N m] held (after saturation)."""
        tau, sat = self.saturate(tau_cmd)  # raises on NaN/inf or wrong length
        q, qd = self._q, self._qd
        h = self.dt / self.substeps
        n = self.arm.n
        accel = self._accel
        for _ in range(self.substeps):
            k1v = accel(q, qd, tau)
            q2 = [q[i] + 0.5 * h * qd[i] for i in range(n)]
            v2 = [qd[i] + 0.5 * h * k1v[i] for i in range(n)]
            k2v = accel(q2, v2, tau)
            q3 = [q[i] + 0.5 * h * v2[i] for i in range(n)]
            v3 = [qd[i] + 0.5 * h * k2v[i] for i in range(n)]
            k3v = accel(q3, v3, tau)
            q4 = [q[i] + h * v3[i] for i in range(n)]
            v4 = [qd[i] + h * k3v[i] for i in range(n)]
            k4v = accel(q4, v4, tau)
            q = [q[i] + h / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]) for i in range(n)]
            qd = [
                qd[i] + h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]) for i in range(n)
            ]
        if not all(math.isfinite(v) for v in q + qd):
            raise FloatingPointError(
                "integration diverged (non-finite state); reduce dt or add substeps"
            )
        self._q, self._qd = q, qd
        self._tau, self._sat = tau, sat
        self.steps += 1
        return self.state()

    # -------------------------------------------------------------- energy
    def energy(self) -> float:
        """Total mechanical energy ``T + V`` [J] of the current state."""
        return self.arm.kinetic_energy(self._q, self._qd) + self.arm.potential_energy(self._q)
