"""Kinematics and rigid-body dynamics of an N-link planar serial arm.

Conventions (the seed's Q1, generalised to N links):

* joint ``i`` rotates about +z; ``q = [q_1 .. q_N]`` are relative joint angles
  [rad], so the absolute angle of link ``i`` is ``phi_i = q_1 + .. + q_i``;
* link ``i`` has length ``l_i`` [m], mass ``m_i`` [kg], its centre of mass at
  ``r_i = com_fraction_i * l_i`` along the link and rotational inertia
  ``I_i`` [kg m^2] about that centre;
* gravity points along -y with magnitude ``g`` [m/s^2];
* the operational coordinates are ``X = [theta, x, y]`` with
  ``theta = sum(q)``: the Jacobian stacks the seed's ``J_R`` (row theta) on
  ``J_p`` (rows x, y).

Everything is computed in one O(N^2) pass over plain floats, which for the
small N of a planar arm is several times faster than small-array numpy
calls; :meth:`PlanarArm.terms` returns every quantity a controller tick or an
integrator stage needs for one state, computed once.

Only numpy (and the standard library) is imported here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["ArmTerms", "PlanarArm", "check_vector"]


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
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: values must be finite, got {arr.tolist()}")
    return arr


class ArmTerms(NamedTuple):
    """Everything derived from one state ``(q, qd)``; arrays are read-only.

    Shapes for an N-link arm: ``joint_positions (N+1, 2)``, ``X (3,)``,
    ``J (3, N)``, ``Jdot_qd (3,)``, ``A (N, N)``, ``b (N,)``, ``gravity (N,)``.
    """

    q: np.ndarray
    qd: np.ndarray
    joint_positions: np.ndarray  # (N+1, 2) [m] base, joints 2..N, end effector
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


class PlanarArm:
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
        # plain-float copies for the inner loops
        self._l = lengths.tolist()
        self._m = masses.tolist()
        self._r = (lengths * fractions).tolist()
        self._I = inertias.tolist()

    def __repr__(self) -> str:
        return (
            f"PlanarArm(link_lengths={self._l}, link_masses={self._m}, "
            f"com_fractions={self.com_fractions.tolist()}, link_inertias={self._I}, "
            f"gravity={self.gravity})"
        )

    # ------------------------------------------------------------------ helpers
    def _q(self, q) -> list[float]:
        return check_vector("q", q, self.n).tolist()

    def _qd(self, qd) -> list[float]:
        return check_vector("qd", qd, self.n).tolist()

    def _kinematics(self, q: list[float], qd: list[float] | None):
        """Absolute angles, joint positions, COM positions and (if qd) velocities.

        Returns lists: ``c, s`` (cos/sin of phi_i), ``P`` joint positions
        (N+1 points), ``C`` COM positions, ``w`` absolute link rates.
        """
        n = self.n
        c = [0.0] * n
        s = [0.0] * n
        px = [0.0] * (n + 1)
        py = [0.0] * (n + 1)
        cx = [0.0] * n
        cy = [0.0] * n
        phi = 0.0
        x = y = 0.0
        for i in range(n):
            phi += q[i]
            ci = math.cos(phi)
            si = math.sin(phi)
            c[i] = ci
            s[i] = si
            r = self._r[i]
            cx[i] = x + r * ci
            cy[i] = y + r * si
            x += self._l[i] * ci
            y += self._l[i] * si
            px[i + 1] = x
            py[i + 1] = y
        w = None
        if qd is not None:
            w = [0.0] * n
            acc = 0.0
            for i in range(n):
                acc += qd[i]
                w[i] = acc
        return c, s, px, py, cx, cy, w

    def _dynamics(self, q: list[float], qd: list[float]):
        """Mass matrix (list of rows), bias and gravity (lists) for one state.

        With ``P_j`` the position of joint j and ``C_i`` the COM of link i,
        ``A_jk = sum_{i >= max(j,k)} m_i (C_i - P_j).(C_i - P_k) + I_i``,
        ``g_j = g sum_{i >= j} m_i (C_i - P_j)_x``  (gradient of sum m_i g y_i),
        ``c_j = sum_{i >= j} ((C_i - P_j) x m_i a_i)_z`` where ``a_i`` is the
        COM acceleration at zero joint acceleration (J-dot qd of C_i):
        ``a_i = -sum_{k<i} l_k w_k^2 e_k - r_i w_i^2 e_i``.
        Suffix sums over i >= k make each entry O(1).  Also returns the
        kinematics ``(c, s, px, py, w)`` it computed on the way.
        """
        n = self.n
        c, s, px, py, cx, cy, w = self._kinematics(q, qd)
        m, r, inertia, lengths = self._m, self._r, self._I, self._l
        # COM accelerations at qdd = 0, as inertial forces f_i = m_i a_i
        fxs = [0.0] * n
        fys = [0.0] * n
        axp = ayp = 0.0  # acceleration of joint i at qdd = 0
        for i in range(n):
            w2 = w[i] * w[i]
            wc = w2 * c[i]
            ws = w2 * s[i]
            fxs[i] = m[i] * (axp - r[i] * wc)
            fys[i] = m[i] * (ayp - r[i] * ws)
            axp -= lengths[i] * wc
            ayp -= lengths[i] * ws
        # suffix sums over links i >= k, then the entries that use them
        s0 = s1x = s1y = s2 = fx = fy = mom = 0.0
        A = [[0.0] * n for _ in range(n)]
        grav = [0.0] * n
        bias = [0.0] * n
        g = self.gravity
        for k in range(n - 1, -1, -1):
            mk, cxk, cyk, fxk, fyk = m[k], cx[k], cy[k], fxs[k], fys[k]
            s0 += mk
            s1x += mk * cxk
            s1y += mk * cyk
            s2 += mk * (cxk * cxk + cyk * cyk) + inertia[k]
            fx += fxk
            fy += fyk
            mom += cxk * fyk - cyk * fxk
            pkx, pky = px[k], py[k]
            gk = g * (s1x - pkx * s0)
            grav[k] = gk
            bias[k] = gk + mom - (pkx * fy - pky * fx)
            # A_jk for j <= k:  s2 - s1.(P_j + P_k) + s0 P_j.P_k
            base = s2 - s1x * pkx - s1y * pky
            ux = s0 * pkx - s1x
            uy = s0 * pky - s1y
            Ak = A[k]
            for j in range(k + 1):
                v = base + px[j] * ux + py[j] * uy
                Ak[j] = v
                A[j][k] = v
        return A, bias, grav, (c, s, px, py, w)

    # ------------------------------------------------------------- public API
    def forward_kinematics(self, q) -> np.ndarray:
        """``[theta, x, y]`` of the end effector (seed Q1A):
        ``x = sum_i l_i cos(phi_i)``, ``y = sum_i l_i sin(phi_i)``, ``theta = sum q``."""
        qq = self._q(q)
        _, _, px, py, _, _, _ = self._kinematics(qq, None)
        return np.array([math.fsum(qq), px[-1], py[-1]])

    def joint_positions(self, q) -> np.ndarray:
        """``(N+1, 2)`` positions [m]: the base, each further joint, the end effector."""
        _, _, px, py, _, _, _ = self._kinematics(self._q(q), None)
        return np.column_stack([px, py])

    def _jacobian_lists(self, px, py):
        n = self.n
        ex, ey = px[n], py[n]
        # column k of J_p: z x (p_ee - P_k)  (seed Q1B); row theta: ones (Q1C)
        return [-(ey - py[k]) for k in range(n)], [ex - px[k] for k in range(n)]

    def jacobian(self, q) -> np.ndarray:
        """``(3, N)`` Jacobian ``d(theta, x, y)/dq``: ``J_R = [1 .. 1]`` on ``J_p``."""
        _, _, px, py, _, _, _ = self._kinematics(self._q(q), None)
        jx, jy = self._jacobian_lists(px, py)
        return np.array([[1.0] * self.n, jx, jy])

    def jacobian_dot_qdot(self, q, qd) -> np.ndarray:
        """``(3,)`` J-dot qd: the end-effector acceleration at zero joint acceleration,
        ``[0, -sum_i l_i w_i^2 cos(phi_i), -sum_i l_i w_i^2 sin(phi_i)]`` with
        ``w_i = qd_1 + .. + qd_i``."""
        c, s, _, _, _, _, w = self._kinematics(self._q(q), self._qd(qd))
        return np.array(self._jdot_qd_lists(c, s, w))

    def _jdot_qd_lists(self, c, s, w):
        ax = ay = 0.0
        for i in range(self.n):
            w2 = w[i] * w[i]
            ax -= self._l[i] * w2 * c[i]
            ay -= self._l[i] * w2 * s[i]
        return [0.0, ax, ay]

    def mass_matrix(self, q) -> np.ndarray:
        """``(N, N)`` joint-space inertia ``A(q)``, symmetric positive definite."""
        qq = self._q(q)
        A, _, _, _ = self._dynamics(qq, [0.0] * self.n)
        return np.array(A)

    def bias_forces(self, q, qd) -> np.ndarray:
        """``(N,)`` ``b(q, qd)``: Coriolis/centrifugal plus gravity torques, so that
        ``A(q) qdd + b(q, qd) = tau``."""
        _, bias, _, _ = self._dynamics(self._q(q), self._qd(qd))
        return np.array(bias)

    def gravity_torques(self, q) -> np.ndarray:
        """``(N,)`` gravity part of ``b``: the gradient of the potential energy."""
        _, _, grav, _ = self._dynamics(self._q(q), [0.0] * self.n)
        return np.array(grav)

    def terms(self, q, qd) -> ArmTerms:
        """All kinematic and dynamic terms of one state, computed once."""
        qq = self._fast_list("q", q)
        qdd = self._fast_list("qd", qd)
        A, bias, grav, (c, s, px, py, w) = self._dynamics(qq, qdd)
        n = self.n
        ex, ey = px[n], py[n]
        jx = [py[k] - ey for k in range(n)]
        jy = [ex - px[k] for k in range(n)]
        xd = [sum(qdd), sum(a * b for a, b in zip(jx, qdd)), sum(a * b for a, b in zip(jy, qdd))]
        arrays = (
            np.array(qq),
            np.array(qdd),
            np.array([px, py]).T,
            np.array([sum(qq), ex, ey]),
            np.array(xd),
            np.array([[1.0] * n, jx, jy]),
            np.array(self._jdot_qd_lists(c, s, w)),
            np.array(A),
            np.array(bias),
            np.array(grav),
        )
        for a in arrays:
            a.flags.writeable = False
        return ArmTerms(*arrays)

    def _fast_list(self, name: str, v) -> list[float]:
        """``v`` as a list of N finite floats (cheap check for the per-tick path)."""
        try:
            out = v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]
        except (TypeError, ValueError):
            return check_vector(name, v, self.n).tolist()  # raises with the full reason
        if len(out) != self.n or not all(isinstance(x, float) and math.isfinite(x) for x in out):
            return check_vector(name, v, self.n).tolist()
        return out

    def forward_dynamics_lists(self, q: list[float], qd: list[float], tau: list[float]):
        """``qdd = A^-1 (tau - b)`` on plain float lists (the integrator's hot path).

        No validation: callers pass finite lists of length N.  The symmetric
        positive-definite system is solved by elimination without pivoting.
        """
        A, bias, _, _ = self._dynamics(q, qd)
        n = self.n
        rhs = [tau[i] - bias[i] for i in range(n)]
        return solve_spd_inplace(A, rhs)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """``qdd = A(q)^-1 (tau - b(q, qd))`` for a net joint torque ``tau``."""
        t = check_vector("tau", tau, self.n).tolist()
        return np.array(self.forward_dynamics_lists(self._q(q), self._qd(qd), t))

    def kinetic_energy(self, q, qd) -> float:
        """``T = 1/2 qd^T A(q) qd`` [J]."""
        qd_arr = check_vector("qd", qd, self.n)
        return 0.5 * float(qd_arr @ self.mass_matrix(q) @ qd_arr)

    def potential_energy(self, q) -> float:
        """``V = sum_i m_i g y_i`` [J], with the COM heights ``y_i`` and ``V = 0`` at y = 0."""
        _, _, _, _, _, cy, _ = self._kinematics(self._q(q), None)
        return self.gravity * math.fsum(m * y for m, y in zip(self._m, cy))

    def com_positions(self, q) -> np.ndarray:
        """``(N, 2)`` centre-of-mass positions of the links [m]."""
        _, _, _, _, cx, cy, _ = self._kinematics(self._q(q), None)
        return np.column_stack([cx, cy])


def solve_spd_inplace(A: list[list[float]], rhs: list[float]) -> list[float]:
    """Solve ``A x = rhs`` for a symmetric positive-definite ``A`` given as lists.

    Gaussian elimination without pivoting (stable for SPD matrices); ``A`` and
    ``rhs`` are overwritten.  Raises LinAlgError for a non-positive pivot.
    """
    n = len(rhs)
    for k in range(n):
        Ak = A[k]
        piv = Ak[k]
        if not piv > 0.0:
            raise np.linalg.LinAlgError("mass matrix is not positive definite")
        inv = 1.0 / piv
        rk = rhs[k]
        for i in range(k + 1, n):
            Ai = A[i]
            f = Ai[k] * inv
            for j in range(k + 1, n):
                Ai[j] -= f * Ak[j]
            rhs[i] -= f * rk
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        Ai = A[i]
        acc = rhs[i]
        for k in range(i + 1, n):
            acc -= Ai[k] * x[k]
        x[i] = acc / Ai[i]
    return x
