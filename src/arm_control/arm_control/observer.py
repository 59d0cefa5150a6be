"""The generalized-momentum disturbance observer (De Luca & Mattone 2003).

With the generalized momentum ``p = A(q) qd``, Lagrange's equations give

    p-dot = tau + tau_d + dT/dq - g(q)

where ``tau`` is the commanded joint torque, ``tau_d`` every joint torque the
model does not know (the plant's friction and stiction, a push) and
``dT/dq = 1/2 qd^T (dA/dq) qd``.  The observer's residual

    r(t) = K_O ( p(t) - p(0) - int_0^t (tau + dT/dq - g(q) + r) ds )

obeys ``r-dot = K_O (tau_d - r)``: each joint's ``r`` follows ``tau_d`` through
a first-order lag of bandwidth ``K_O`` [1/s], from q, qd, the model and the
torque alone (no acceleration, no inverse of A).  The controller subtracts
``r`` from its command, so the stack sees the plant it models.

Discrete time: each tick the integral takes the torque commanded at the last
tick (held over the period, as the simulator holds it) and the trapezoid of
``dT/dq - g(q)``.  A gap in the states (no tick for more than ``max_gap``) or
a step back in time restarts the observer from the current momentum.  Pure
numpy plus the model's compiled kernels.
"""

from __future__ import annotations

import math

import numpy as np

from arm_sim.model import ArmTerms
from arm_sim.robot_model import RobotModel

__all__ = ["MomentumObserver"]


class MomentumObserver:
    """``r``, the estimate of the unmodelled joint torque ``tau_d`` (see the module doc)."""

    def __init__(self, arm: RobotModel, gain: float, max_gap: float = 0.05) -> None:
        gain = float(gain)
        if not (math.isfinite(gain) and gain > 0.0):
            raise ValueError(
                f"disturbance_observer.gain: must be finite and > 0 [1/s], got {gain!r}"
            )
        self.arm = arm
        self.gain = gain
        self.max_gap = float(max_gap)
        n = arm.n
        self.r = np.zeros(n)
        self._p0 = np.zeros(n)
        self._integral = np.zeros(n)
        self._beta = np.zeros(n)  # dT/dq - g(q) at the last tick
        self._scratch = np.zeros(n)
        self._t: float | None = None

    def reset(self) -> None:
        """Forget the past: the next update restarts from its momentum with r = 0."""
        self._t = None
        self.r[:] = 0.0

    def update(self, t: float, terms: ArmTerms, tau_prev: np.ndarray | None) -> np.ndarray:
        """The residual at state ``terms`` (time ``t``), given ``tau_prev``, the torque
        commanded at the previous update (None: none yet).  Returns ``r`` (the
        observer's array, valid until the next update)."""
        p = terms.A @ terms.qd
        beta = self.arm.kinetic_energy_gradient(terms.q, terms.qd, self._scratch) - terms.gravity
        last = self._t
        dt = -1.0 if last is None else t - last
        if tau_prev is None or not (0.0 < dt <= self.max_gap):
            self._p0[:] = p
            self._integral[:] = 0.0
            self.r[:] = 0.0
        else:
            self._integral += (tau_prev + self.r + 0.5 * (beta + self._beta)) * dt
            self.r[:] = self.gain * (p - self._p0 - self._integral)
        self._beta[:] = beta
        self._t = t
        return self.r
