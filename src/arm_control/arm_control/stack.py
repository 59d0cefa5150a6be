"""The strict-priority task stack with dynamically consistent null-space projection.

For levels k = 1..K (highest priority first) with the projector ``N_0 = I``:

    J_k|prev      = J_k N_{k-1}                                   (m_k, N)
    Lambda_k|prev = (J_k|prev A^-1 J_k|prev^T)^+                  (damped near singularities)
    F_k|prev      = Lambda_k|prev (Xdd_k_ref - Jdot_k qd - J_k A^-1 tau_{<k})
    tau_k         = J_k|prev^T F_k|prev
    Jbar_k|prev   = A^-1 J_k|prev^T Lambda_k|prev
    N_k           = N_{k-1} - Jbar_k|prev J_k|prev

    tau = sum_k tau_k + b

This is the seed's Q4/Q5 law (``tau = J_1^T F_1 + J_2|1^T F_2|1 + b`` with
``M_{p/o} = (J_{p/o} A^-1 J_{p/o}^T)^+``, the text's lower-case ``a`` read as
``A``) written as a recursion of any depth.  Two things the seed leaves out are
in: ``- J_k A^-1 tau_{<k}`` makes a lower level compensate what the higher
levels already do to its acceleration (so each level gets exactly its
``Xdd_ref`` where the hierarchy allows), and task activations ``h`` in [0, 1]
blend a task in and out continuously.

Because ``J_j A^-1 N_{k-1}^T = 0`` for every higher level j, a lower level
never changes a higher level's acceleration.  A one-level joint stack is the
seed's Q2 law ``tau = A qdd_ref + b``; a one-level [theta, x, y] stack on a
three-link arm is Q3's ``tau = A J^+ (Xdd_ref - Jdot qd) + b``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from arm_control.state import ControlState
from arm_control.tasks import Reference, Task
from arm_msgs_py.paramspec import ParamError

__all__ = ["LevelResult", "StackResult", "TaskStack", "damped_pinv_psd"]


def damped_pinv_psd(M: np.ndarray, threshold: float) -> tuple[np.ndarray, int]:
    """Pseudo-inverse of a symmetric positive semi-definite ``M``, damped near rank loss.

    With ``M = V diag(s) V^T``, each eigenvalue becomes ``s / (s^2 + lam^2)`` with
    ``lam^2 = (1 - (s / eps)^2) eps^2`` for ``s < eps`` and 0 above (selective
    damping): exact ``1/s`` away from singularities, continuous, bounded by
    ``~1/eps``, and 0 in the exact null space.  ``eps = threshold``.  Also returns
    the numerical rank (eigenvalues >= eps).
    """
    m = M.shape[0]
    if m == 1:
        s = float(M[0, 0])
        return np.array([[_damped_inverse(s, threshold)]]), int(s >= threshold)
    if m == 2:  # closed form: the common case of an x, y task
        a, b, c = float(M[0, 0]), float(M[0, 1]), float(M[1, 1])
        half_tr, root = 0.5 * (a + c), math.hypot(0.5 * (a - c), b)
        if half_tr - root >= threshold:
            det = a * c - b * b
            return np.array([[c / det, -b / det], [-b / det, a / det]]), 2
    s, V = np.linalg.eigh(M)
    inv = [_damped_inverse(x, threshold) for x in s.tolist()]
    return (V * inv) @ V.T, sum(x >= threshold for x in s.tolist())


def _damped_inverse(s: float, eps: float) -> float:
    if s >= eps:
        return 1.0 / s
    if s <= 0.0:
        return 0.0
    lam2 = (1.0 - (s / eps) ** 2) * eps * eps
    return s / (s * s + lam2)


class LevelResult(NamedTuple):
    """One level of a stack evaluation (for diagnostics, plots and tests)."""

    name: str
    coordinates: tuple[str, ...]
    error: np.ndarray  # (m,) X_des - X
    acceleration: np.ndarray  # (m,) Xdd_ref asked for
    activation: np.ndarray  # (m,) in [0, 1]
    torque: np.ndarray  # (N,) this level's contribution tau_k
    rank: int  # numerical rank of J_k|prev (0: the level has no freedom left)


class StackResult(NamedTuple):
    tau: np.ndarray  # (N,) total torque, b included
    levels: tuple[LevelResult, ...]


class TaskStack:
    """Tasks in priority order (highest first); ``compute`` runs the recursion above.

    ``singularity_threshold`` [1/kg, i.e. the units of ``J A^-1 J^T``] is where
    the selective damping of ``Lambda`` starts.
    """

    def __init__(self, tasks: Sequence[Task], singularity_threshold: float = 1e-3) -> None:
        if not tasks:
            raise ParamError("task_stack: the stack needs at least one task")
        names = [t.name for t in tasks]
        if len(set(names)) != len(names):
            raise ParamError(f"task_stack: each task may appear once, got {names}")
        eps = float(singularity_threshold)
        if not (math.isfinite(eps) and eps > 0.0):
            raise ParamError(
                f"singularity_threshold: must be finite and > 0, got {singularity_threshold!r}"
            )
        self.tasks = tuple(tasks)
        self.singularity_threshold = eps

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.tasks)

    def compute(self, state: ControlState, references: Mapping[str, Reference]) -> StackResult:
        """Torque for one tick; ``references`` maps each task name to its reference.

        Rows with activation 0 are left out and rows with activation 1 are in
        the strict hierarchy.  A row with ``0 < h < 1`` is blended: the torque is
        ``(1 - h) tau(row out) + h tau(row in)``, each a strict-hierarchy torque,
        recursively over all partly active rows (weights multiply).  This keeps
        the torque continuous as a task switches on, without the amplification
        a partly active projector causes in the levels below it (their
        ``J N`` gains singular values ~h that ``Lambda`` would invert).
        """
        terms = [task.evaluate(state, references[task.name]) for task in self.tasks]
        masks: list[np.ndarray | None] = []
        partial: list[tuple[int, int, float]] = []
        for k, tt in enumerate(terms):
            h = tt.activation
            if h is None or np.all(h >= 1.0):
                masks.append(None)  # every row in
                continue
            masks.append(h >= 1.0)
            partial.extend((k, int(r), float(h[r])) for r in np.flatnonzero((h > 0.0) & (h < 1.0)))
        if len(partial) > 6:
            raise ValueError(
                f"{len(partial)} partly active task rows at once; at most 6 are blended"
            )
        n = state.n
        if not partial:  # the common case: one strict pass
            tau_sum, level_tau, ranks = self._strict(state, terms, masks)
        else:
            tau_sum = np.zeros(n)
            level_tau = [np.zeros(n) for _ in terms]
            best = -1.0
            for combo in range(1 << len(partial)):
                weight = 1.0
                combo_masks = [None if m is None else m.copy() for m in masks]
                for bit, (k, r, h) in enumerate(partial):
                    on = bool(combo >> bit & 1)
                    weight *= h if on else 1.0 - h
                    combo_masks[k][r] = on
                tau, taus, combo_ranks = self._strict(state, terms, combo_masks)
                tau_sum = tau_sum + weight * tau
                level_tau = [acc + weight * t_k for acc, t_k in zip(level_tau, taus)]
                if weight > best:
                    best, ranks = weight, combo_ranks
        levels = tuple(
            LevelResult(
                task.name,
                task.coordinates,
                tt.error,
                tt.acceleration,
                np.ones(tt.J.shape[0]) if tt.activation is None else tt.activation,
                level_tau[k],
                ranks[k],
            )
            for k, (task, tt) in enumerate(zip(self.tasks, terms))
        )
        return StackResult(tau_sum + state.terms.b, levels)

    def _strict(self, state: ControlState, terms, masks):
        """The strict recursion over the rows that ``masks`` keep (None: all rows).

        Returns the summed task torque (b excluded), each level's torque and rank.
        """
        n = state.n
        A_inv = state.A_inv
        N = None  # the identity, kept implicit until the first level changes it
        tau_tasks = None  # zero until the first level adds to it
        taus = []
        ranks = []
        eps = self.singularity_threshold
        last = len(terms) - 1
        for k, (tt, mask) in enumerate(zip(terms, masks)):
            if mask is None:
                J, acc, jdot = tt.J, tt.acceleration, tt.Jdot_qd
            elif not mask.any():
                taus.append(np.zeros(n))
                ranks.append(0)
                continue
            else:
                J, acc, jdot = tt.J[mask], tt.acceleration[mask], tt.Jdot_qd[mask]
            Jp = J if N is None else J @ N  # J_k|prev            (m, N)
            JpAinv = Jp @ A_inv  #                                  (m, N)
            Lam, rank = damped_pinv_psd(JpAinv @ Jp.T, eps)  # Lambda_k|prev (m, m)
            if tau_tasks is None:
                F = Lam @ (acc - jdot)
            else:  # minus what the levels above already do to this task
                F = Lam @ (acc - jdot - J @ (A_inv @ tau_tasks))
            tau_k = Jp.T @ F
            tau_tasks = tau_k if tau_tasks is None else tau_tasks + tau_k
            taus.append(tau_k)
            ranks.append(rank)
            if k < last:
                Jbar_Jp = JpAinv.T @ (Lam @ Jp)  # Jbar_k|prev J_k|prev, A^-1 symmetric
                N = (np.eye(n) - Jbar_Jp) if N is None else N - Jbar_Jp
        return (np.zeros(n) if tau_tasks is None else tau_tasks), taus, ranks
