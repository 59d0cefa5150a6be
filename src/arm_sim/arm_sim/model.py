"""Kinematics and rigid-body dynamics of an N-link planar serial arm.

Conventions (the assignment's Q1, generalised to N links):

* joint ``i`` rotates about +z; ``q = [q_1 .. q_N]`` are relative joint angles
  [rad], so the absolute angle of link ``i`` is ``phi_i = q_1 + .. + q_i``;
* link ``i`` has length ``l_i`` [m], mass ``m_i`` [kg], its centre of mass at
  ``r_i = com_fraction_i * l_i`` along the link and rotational inertia
  ``I_i`` [kg m^2] about that centre;
* gravity points along -y with magnitude ``g`` [m/s^2];
* the operational coordinates are ``X = [theta, x, y]`` with
  ``theta = sum(q)``: the Jacobian stacks the assignment's ``J_R`` (row theta) on
  ``J_p`` (rows x, y).

Everything is computed in one O(N^2) pass by the compiled core
(:mod:`arm_sim.kernels`); this class validates inputs and holds the
parameters; it implements :class:`arm_sim.robot_model.RobotModel`.  :meth:`PlanarArm.terms` returns every quantity a controller tick
needs for one state, computed once, optionally into arrays the caller keeps.

Only numpy, numba (through the kernels), :mod:`arm_msgs_py.names` and the standard library
are imported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from arm_msgs_py.names import OPERATIONAL
from arm_sim import kernels
from arm_sim.robot_model import RobotModel

__all__ = ["ArmTerms", "PlanarArm", "check_vector", "safe_torque"]


def safe_torque(gravity: np.ndarray, qd: np.ndarray, damping: float) -> np.ndarray:
    """``g(q) - D qd``: gravity compensation and joint damping, the torque that holds
    the arm still without a task (the simulator's safe torque when no command comes,
    ``safe_damping`` D; the controller's fallback when its stack cannot be evaluated,
    ``fallback_damping`` D).  ``gravity`` is ``g(q)`` of the model at hand."""
    return gravity - damping * qd


def check_vector(name: str, value, length: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array, or raise ValueError.

    ``name`` is used in the message; ``length``, if given, is the required size.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a sequence of numbers, got {value!r}") from exc
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D sequence, got shape {arr.shape}")
    if length is not None and arr.shape[0] != length:
        raise ValueError(f"{name}: expected {length} values, got {arr.shape[0]}")
    if not kernels.all_finite(arr):
        raise ValueError(f"{name}: values must be finite, got {arr.tolist()}")
    return arr


class ArmTerms(NamedTuple):
    """Everything derived from one state ``(q, qd)`` (read-only unless filled in place).

    Shapes for an N-link arm: ``joint_positions (N+1, 2)``, ``com_positions (N, 2)``, ``X (3,)``,
    ``J (3, N)``, ``Jdot_qd (3,)``, ``A (N, N)``, ``b (N,)``, ``gravity (N,)``.
    """

    q: np.ndarray
    qd: np.ndarray
    joint_positions: np.ndarray  # (N+1, 2) [m] base, joints 2..N, end effector
    com_positions: np.ndarray  # (N, 2) [m] link centres of mass
    X: np.ndarray  # (3,) [rad, m, m] theta, x, y of the end effector
    Xd: np.ndarray  # (3,) J qd
    J: np.ndarray  # (3, N) rows theta, x, y
    Jdot_qd: np.ndarray  # (3,)
    A: np.ndarray  # (N, N) [kg m^2] joint-space inertia
    b: np.ndarray  # (N,) [N m] Coriolis/centrifugal + gravity
    gravity: np.ndarray  # (N,) [N m] gravity part of b


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class PlanarArm(RobotModel):
    """An N-link planar serial arm (see the module docstring for conventions).

    Parameters are sequences of length N: ``link_lengths`` [m] > 0,
    ``link_masses`` [kg] > 0, ``com_fractions`` in [0, 1], ``link_inertias``
    [kg m^2] >= 0 about each link's centre of mass; ``gravity`` [m/s^2] >= 0
    along -y.  Invalid values raise ``ValueError`` naming the argument.
    """

    def __init__(
        self,
        link_lengths: Sequence[float],
        link_masses: Sequence[float],
        com_fractions: Sequence[float],
        link_inertias: Sequence[float],
        gravity: float = 9.81,
    ) -> None:
        lengths = check_vector("link_lengths", link_lengths)
        n = lengths.shape[0]
        if n < 1:
            raise ValueError("link_lengths: an arm needs at least one link")
        masses = check_vector("link_masses", link_masses, n)
        fractions = check_vector("com_fractions", com_fractions, n)
        inertias = check_vector("link_inertias", link_inertias, n)
        if np.any(lengths <= 0.0):
            raise ValueError(f"link_lengths: must be > 0, got {lengths.tolist()}")
        if np.any(masses <= 0.0):
            raise ValueError(f"link_masses: must be > 0, got {masses.tolist()}")
        if np.any((fractions < 0.0) | (fractions > 1.0)):
            raise ValueError(f"com_fractions: must be in [0, 1], got {fractions.tolist()}")
        if np.any(inertias < 0.0):
            raise ValueError(f"link_inertias: must be >= 0, got {inertias.tolist()}")
        try:
            g = float(gravity)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"gravity: expected a number, got {gravity!r}") from exc
        if not math.isfinite(g) or g < 0.0:
            raise ValueError(f"gravity: must be finite and >= 0 (it points along -y), got {g}")
        self.n = n
        self.link_lengths = _frozen(lengths.copy())
        self.link_masses = _frozen(masses.copy())
        self.com_fractions = _frozen(fractions.copy())
        self.link_inertias = _frozen(inertias.copy())
        self.gravity = g
        # the compiled core's view of the arm: rows l, m, r = com_fraction * l, I
        self._geom = np.ascontiguousarray(
            np.stack([lengths, masses, lengths * fractions, inertias])
        )
        self._geom.flags.writeable = False

    @property
    def coordinates(self) -> tuple[str, ...]:
        """``theta, x, y``: the end effector's angle and position in the plane."""
        return OPERATIONAL

    def __repr__(self) -> str:
        return (
            f"PlanarArm(link_lengths={self.link_lengths.tolist()}, "
            f"link_masses={self.link_masses.tolist()}, "
            f"com_fractions={self.com_fractions.tolist()}, "
            f"link_inertias={self.link_inertias.tolist()}, gravity={self.gravity})"
        )

    # ------------------------------------------------------------------ helpers
    def _q(self, q) -> np.ndarray:
        return check_vector("q", q, self.n)

    def _qd(self, qd) -> np.ndarray:
        return check_vector("qd", qd, self.n)

    def new_terms(self) -> ArmTerms:
        """A writable :class:`ArmTerms` to pass to :meth:`terms` as ``out``."""
        n = self.n
        return ArmTerms(
            np.zeros(n),
            np.zeros(n),
            np.zeros((n + 1, 2)),
            np.zeros((n, 2)),
            np.zeros(3),
            np.zeros(3),
            np.zeros((3, n)),
            np.zeros(3),
            np.zeros((n, n)),
            np.zeros(n),
            np.zeros(n),
        )

    # ------------------------------------------------------------- public API
    def terms(self, q, qd, out: ArmTerms | None = None) -> ArmTerms:
        """All kinematic and dynamic terms of one state, computed once.

        Without ``out`` the result is new and read-only.  With ``out`` (from
        :meth:`new_terms`) its arrays are filled in place and it is returned:
        the per-tick path, which allocates nothing.
        """
        t = self.new_terms() if out is None else out
        try:
            t.q[:] = q
            t.qd[:] = qd
        except (TypeError, ValueError):
            t.q[:] = self._q(q)  # raises with the reason
            t.qd[:] = self._qd(qd)
        if not (kernels.all_finite(t.q) and kernels.all_finite(t.qd)):
            self._q(q)  # raises with the reason
            self._qd(qd)
        kernels.compute_terms(
            self._geom, self.gravity, t.q, t.qd, t.joint_positions, t.com_positions,
            t.X, t.Xd, t.J, t.Jdot_qd, t.A, t.b, t.gravity,
        )  # fmt: skip
        if out is None:
            for a in t:
                a.flags.writeable = False
        return t

    def forward_kinematics(self, q) -> np.ndarray:
        """``[theta, x, y]`` of the end effector (assignment Q1A):
        ``x = sum_i l_i cos(phi_i)``, ``y = sum_i l_i sin(phi_i)``, ``theta = sum q``."""
        X = np.empty(3)
        kernels.end_effector(self._geom, self._q(q), X)
        return X

    def end_effector(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`forward_kinematics` into ``out`` (3,) for a float array ``q`` already
        known valid (the per-tick path: nothing is checked or allocated)."""
        kernels.end_effector(self._geom, q, out)
        return out

    def joint_positions(self, q) -> np.ndarray:
        """``(N+1, 2)`` positions [m]: the base, each further joint, the end effector."""
        n = self.n
        q = self._q(q)
        out = np.empty((n + 1, 2))
        c, s, cx, cy = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        px, py = np.empty(n + 1), np.empty(n + 1)
        kernels.kinematics(self._geom, q, c, s, px, py, cx, cy)
        out[:, 0] = px
        out[:, 1] = py
        return out

    def com_positions(self, q) -> np.ndarray:
        """``(N, 2)`` centre-of-mass positions of the links [m]."""
        return self.terms(q, np.zeros(self.n)).com_positions

    def pose(self, X) -> tuple[np.ndarray, np.ndarray]:
        """``[theta, x, y]`` as a pose: the origin at (x, y, 0), turned theta about +z."""
        h = 0.5 * float(X[0])
        return np.array([X[1], X[2], 0.0]), np.array([0.0, 0.0, math.sin(h), math.cos(h)])

    def jacobian(self, q) -> np.ndarray:
        """``(3, N)`` Jacobian ``d(theta, x, y)/dq``: ``J_R = [1 .. 1]`` on ``J_p``
        (assignment Q1B/Q1C: column k of ``J_p`` is ``z x (p_ee - P_k)``)."""
        return self.terms(q, np.zeros(self.n)).J

    def jacobian_dot_qdot(self, q, qd) -> np.ndarray:
        """``(3,)`` J-dot qd: the end-effector acceleration at zero joint acceleration,
        ``[0, -sum_i l_i w_i^2 cos(phi_i), -sum_i l_i w_i^2 sin(phi_i)]`` with
        ``w_i = qd_1 + .. + qd_i``."""
        return self.terms(q, qd).Jdot_qd

    def mass_matrix(self, q) -> np.ndarray:
        """``(N, N)`` joint-space inertia ``A(q)``, symmetric positive definite."""
        return self.terms(q, np.zeros(self.n)).A

    def bias_forces(self, q, qd) -> np.ndarray:
        """``(N,)`` ``b(q, qd)``: Coriolis/centrifugal plus gravity torques, so that
        ``A(q) qdd + b(q, qd) = tau``."""
        return self.terms(q, qd).b

    def gravity_torques(self, q) -> np.ndarray:
        """``(N,)`` gravity part of ``b``: the gradient of the potential energy."""
        return self.terms(q, np.zeros(self.n)).gravity

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """``qdd = A(q)^-1 (tau - b(q, qd))`` for a net joint torque ``tau``."""
        t = check_vector("tau", tau, self.n)
        qdd = np.empty(self.n)
        if not kernels.forward_dynamics(self._geom, self.gravity, self._q(q), self._qd(qd), t, qdd):
            raise np.linalg.LinAlgError("mass matrix is not positive definite")
        return qdd

    def kinetic_energy(self, q, qd) -> float:
        """``T = 1/2 qd^T A(q) qd`` [J]."""
        qd_arr = self._qd(qd)
        return 0.5 * float(qd_arr @ self.mass_matrix(q) @ qd_arr)

    def kinetic_energy_gradient(self, q, qd, out: np.ndarray | None = None) -> np.ndarray:
        """``(N,)`` ``dT/dq = 1/2 qd^T (dA/dq_i) qd``, the term of Lagrange's equations
        that the generalized momentum ``p = A qd`` needs: ``p-dot = tau + dT/dq - g(q)``.
        With ``out`` (a float array of N) ``q`` and ``qd`` are taken as valid (the
        per-tick path)."""
        if out is None:
            out = np.empty(self.n)
            q, qd = self._q(q), self._qd(qd)
        kernels.kinetic_gradient(self._geom, q, qd, out)
        return out

    def potential_energy(self, q) -> float:
        """``V = sum_i m_i g y_i`` [J], with the COM heights ``y_i`` and ``V = 0`` at y = 0."""
        cy = self.com_positions(q)[:, 1]
        return self.gravity * math.fsum((self.link_masses * cy).tolist())
