"""The strict-priority task stack with dynamically consistent null-space projection.

For levels k = 1..K (highest priority first) with the projector ``N_0 = I``:

    J_k|prev      = J_k N_{k-1}                                   (m_k, N)
    Lambda_k|prev = (J_k|prev A^-1 J_k|prev^T)^+                  (damped near singularities)
    F_k|prev      = Lambda_k|prev (Xdd_k_ref - Jdot_k qd - J_k A^-1 tau_{<k})
    tau_k         = J_k|prev^T F_k|prev
    Jbar_k|prev   = A^-1 J_k|prev^T Lambda_k|prev
    N_k           = N_{k-1} - Jbar_k|prev J_k|prev

    tau = sum_k tau_k + b

This is the assignment's Q4/Q5 law (``tau = J_1^T F_1 + J_2|1^T F_2|1 + b`` with
``M_{p/o} = (J_{p/o} A^-1 J_{p/o}^T)^+``, the text's lower-case ``a`` read as
``A``) written as a recursion of any depth.  ``- J_k A^-1 tau_{<k}`` (which the
assignment leaves out) makes a lower level compensate what the higher levels already
do to its acceleration, so each level gets exactly its ``Xdd_ref`` where the
hierarchy allows.  A one-level joint stack is the assignment's Q2 law
``tau = A qdd_ref + b``; a one-level [theta, x, y] stack on a three-link arm is
Q3's ``tau = A J^+ (Xdd_ref - Jdot qd) + b``.

What the hierarchy guarantees.  With ``M_k = J_k|prev A^-1 J_k|prev^T = V diag(s_i)
V^T`` (eigenvalues ``s_i`` [1/kg]) and ``eps`` the singularity threshold:

* a **full-rank level** (every ``s_i >= eps``) uses the exact inverse: it gets
  its ``Xdd_ref`` exactly (where the levels above leave it the freedom), and no
  lower level changes its acceleration (``J_k A^-1 N_k^T = 0``), to rounding;
* a **damped level** (some ``s_i < eps``, near a singularity) gets, along each
  such direction, the force of ``s_i / (s_i^2 + lam_i^2)`` with
  ``lam_i^2 = (1 - (s_i/eps)^2) eps^2`` instead of ``1 / s_i`` (bounded by
  ``1 / eps``, so its torque stays finite), and falls short of ``Xdd_ref``
  there by the factor ``lam_i^2 / (s_i^2 + lam_i^2)``.  Its projector keeps the
  exact ``1 / s_i`` down to ``s_i = 2 eps0`` (``eps0 = 1e-6 eps``,
  :data:`~arm_control.kernels.NULL_FRACTION`) and ramps it to 0 at ``eps0``:
  lower levels cannot act along any direction with ``s_i >= 2 eps0``, and along
  the others they change the level's acceleration by at most
  ``sqrt(2 eps0) |A^-1/2 tau_lower|`` (``tau_lower`` their torque).

Inequality levels (barriers, ``Task.inequality``): each row is a lower bound
``J qdd + J-dot qd >= Xdd_ref``.  The rows in the hierarchy are found by an
active-set search (:func:`arm_control.kernels.stack_torque`): a row is in only
where the rest of the stack would cross its bound, and then as an equality at
its level.  The cost grows with the number of rows, not with their
combinations; the torque is continuous as rows come and go (a row joins at the
state where the solution without it just meets its bound).

The recursion itself is compiled (:func:`arm_control.kernels.stack_torque`);
this class lays out the tasks' rows, asks each task to fill its block and
wraps the result.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from arm_control import kernels
from arm_control.kernels import ERR, H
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
    the numerical rank (eigenvalues >= eps).  (:func:`arm_control.kernels.damped_pinv_psd`)
    """
    M = np.ascontiguousarray(M, dtype=float)
    out = np.empty_like(M)
    rank = kernels.damped_pinv_psd(M, float(threshold), out, np.empty_like(M))
    return out, int(rank)


class LevelResult(NamedTuple):
    """One level of a stack evaluation (for diagnostics, plots and tests)."""

    name: str
    coordinates: tuple[str, ...]
    error: np.ndarray  # (m,) X_des - X
    acceleration: np.ndarray  # (m,) Xdd_ref asked for
    activation: np.ndarray  # (m,) 1 in the hierarchy, 0 a barrier row left out
    torque: np.ndarray  # (N,) this level's contribution tau_k
    rank: int  # numerical rank of J_k|prev (0: the level has no freedom left)


class StackResult:
    """The torque of one evaluation and, on demand, each level's part of it.

    ``tau`` is the caller's to keep.  :meth:`columns`, :attr:`level_torques` and
    :attr:`levels` read the stack's workspace, which the next
    :meth:`TaskStack.compute` overwrites (``levels`` copies it): read them before
    the next tick.
    """

    __slots__ = ("_levels", "_stack", "_ws", "active_barrier_rows", "tau")

    def __init__(
        self, tau: np.ndarray, stack: TaskStack, ws: _Workspace, active_barrier_rows: int = 0
    ) -> None:
        self.tau = tau  # (N,) total torque, b included
        self.active_barrier_rows = active_barrier_rows  # barrier rows kept in the hierarchy
        self._stack = stack
        self._ws = ws
        self._levels: tuple[LevelResult, ...] | None = None

    @property
    def level_torques(self) -> np.ndarray:
        """``(K, N)`` each level's torque tau_k (b excluded), a view valid until the next
        :meth:`TaskStack.compute`."""
        return self._ws.level_tau

    def columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Views of every row's error, activation (1 in the hierarchy, 0 a barrier row left
        out) and acceleration asked for (levels in
        priority order), valid until the next :meth:`TaskStack.compute`: to be copied
        at once (into a message, say)."""
        rows, n = self._ws.rows, self._ws.n
        return rows[:, n + ERR], rows[:, n + H], rows[:, n + kernels.ACC]

    @property
    def levels(self) -> tuple[LevelResult, ...]:
        if self._levels is None:
            ws, n = self._ws, self._ws.n
            out = []
            for k, task in enumerate(self._stack.tasks):
                block = ws.blocks[k]
                out.append(
                    LevelResult(
                        task.name,
                        task.coordinates,
                        block[:, n + ERR].copy(),
                        block[:, n + kernels.ACC].copy(),
                        block[:, n + H].copy(),
                        ws.level_tau[k].copy(),
                        int(ws.ranks[k]),
                    )
                )
            self._levels = tuple(out)
        return self._levels


class _Workspace:
    """The arrays one stack evaluation fills (allocated once per stack and arm size)."""

    def __init__(self, dims: Sequence[int], n: int) -> None:
        self.n = n
        self.starts = np.concatenate([[0], np.cumsum(dims)]).astype(np.int64)
        self.rows = np.zeros((int(self.starts[-1]), n + 4))
        self.blocks = [self.rows[a:b] for a, b in zip(self.starts[:-1], self.starts[1:])]
        self.level_tau = np.zeros((len(dims), n))
        self.ranks = np.zeros(len(dims), dtype=np.int64)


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
        self._lower = np.array([bool(t.inequality) for t in self.tasks], dtype=np.bool_)
        self.has_barriers = bool(self._lower.any())  # any inequality (barrier) level
        self.equality_rows = sum(t.dim for t in self.tasks if not t.inequality)
        self._ws: _Workspace | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.tasks)

    def row_slices(self) -> list[slice]:
        """Each level's rows in the stacked (M,) row order of a result."""
        ends = np.cumsum([t.dim for t in self.tasks]).tolist()
        return [slice(a, b) for a, b in zip([0, *ends[:-1]], ends)]

    def compute(self, state: ControlState, references: Mapping[str, Reference]) -> StackResult:
        """Torque for one tick; ``references`` maps each task name to its reference."""
        ws = self._ws
        n = state.n
        if ws is None or ws.n != n:
            ws = self._ws = _Workspace([t.dim for t in self.tasks], n)
        for task, block in zip(self.tasks, ws.blocks):
            task.fill(state, references[task.name], block)
        tau = np.empty(n)
        active = kernels.stack_torque(
            state.A_inv, state.terms.b, ws.rows, ws.starts, self._lower,
            self.singularity_threshold, tau, ws.level_tau, ws.ranks,
        )  # fmt: skip
        return StackResult(tau, self, ws, int(active))
