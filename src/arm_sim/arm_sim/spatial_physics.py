"""The native engine of a spatial arm (:class:`arm_sim.spatial_arm.SpatialArm`): the same
equations, friction, saturation, RK4 and hard joint stops as :class:`arm_sim.physics.ArmPhysics`,
with the forward dynamics of Pinocchio's articulated-body algorithm in place of the compiled
planar model.

    A(q) qdd + b(q, qd) + tau_f(qd) = sat(tau_cmd)

The friction and the saturation are the compiled core's (:func:`arm_sim.kernels.friction_torques`,
:func:`arm_sim.kernels.saturate`); the joint stop is :func:`arm_sim.kernels.joint_stop`'s
plastic impact (the displacement and the impulse in the kinetic-energy metric, its compiled
projection, then no energy gained) over the model's mass matrix and energies.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from arm_sim import kernels
from arm_sim.kernels.integrator import _project_out  # the compiled stop's own projection
from arm_sim.physics import ArmPhysics
from arm_sim.spatial_arm import SpatialArm

__all__ = ["SpatialPhysics"]


class SpatialPhysics(ArmPhysics):
    """:class:`ArmPhysics` for a :class:`SpatialArm` (native engine, no contacts)."""

    def __init__(self, arm: SpatialArm, *args, **kwargs) -> None:
        if not isinstance(arm, SpatialArm):
            raise TypeError(f"SpatialPhysics integrates a SpatialArm, got {type(arm).__name__}")
        super().__init__(arm, *args, **kwargs)
        self._data = arm.model.createData()  # the integrator's own (the model's is shared)
        self._tf = np.zeros(arm.n)
        self._ts = np.zeros(arm.n)
        self._ss = np.zeros(arm.n, dtype=np.bool_)

    def _geometry(self):
        return None  # the articulated-body algorithm needs no link table

    def _accel(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        _, _, fric, vs, ve = self._core
        kernels.friction_torques(fric, vs, ve, qd, self._tf)
        arm = self.arm
        qc = pin.integrate(arm.model, arm._neutral, q) if arm._continuous else q
        return pin.aba(arm.model, self._data, qc, qd, self._ts - self._tf).copy()

    def advance(self, tau_cmd) -> None:
        self._take_saturated(tau_cmd, self._ts, self._ss)
        h = self._h
        q, v = self._q.copy(), self._qd.copy()
        for _ in range(self.substeps):
            k1 = self._accel(q, v)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * k1
            k2 = self._accel(q2, v2)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * k2
            k3 = self._accel(q3, v3)
            q4, v4 = q + h * v3, v + h * k3
            k4 = self._accel(q4, v4)
            q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            if np.any((q < self.lower) | (q > self.upper)):
                self._joint_stop(q, v)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise FloatingPointError(
                "integration diverged (non-finite state); reduce dt or add substeps"
            )
        self._q[:], self._qd[:] = q, v
        self._tau[:], self._sat[:] = self._ts, self._ss
        _, _, fric, vs, ve = self._core
        kernels.friction_torques(fric, vs, ve, self._qd, self._tau_f)
        self.steps += 1

    def _joint_stop(self, q: np.ndarray, qd: np.ndarray) -> None:
        """The plastic stop of :func:`arm_sim.kernels.joint_stop`, in place."""
        arm, lo, hi = self.arm, self.lower, self.upper
        e_before = arm.kinetic_energy(q, qd) + arm.potential_energy(q)
        _project_out(np.linalg.inv(arm.mass_matrix(q)), lo, hi, q, q, False)
        np.clip(q, lo, hi, out=q)
        _project_out(np.linalg.inv(arm.mass_matrix(q)), lo, hi, qd, q, True)
        v_only = arm.potential_energy(q)
        kinetic = arm.kinetic_energy(q, qd)
        if kinetic + v_only > e_before:
            room = e_before - v_only
            qd *= math.sqrt(room / kinetic) if room > 0.0 and kinetic > 0.0 else 0.0

    def warm_up(self) -> None:
        """The compiled friction and saturation, loaded now (nothing else compiles)."""
        kernels.friction_torques(*self._core[2:], self._qd, self._tf)
        kernels.saturate(np.zeros(self.arm.n), self.torque_limits, self._ts, self._ss)
