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
from arm_control.errors import StackError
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
    rank = kernels.damped_pinv_psd(M, float(threshold), out)
    return out, int(rank)


class LevelResult(NamedTuple):
    """One level of a stack evaluation (for diagnostics, plots and tests)."""

    name: str
    coordinates: tuple[str, ...]
    error: np.ndarray  # (m,) X_des - X
    acceleration: np.ndarray  # (m,) Xdd_ref asked for
    activation: np.ndarray  # (m,) in [0, 1]
    torque: np.ndarray  # (N,) this level's contribution tau_k
    rank: int  # numerical rank of J_k|prev (0: the level has no freedom left)


class StackResult:
    """The torque of one evaluation and, on demand, each level's part of it.

    ``tau`` is the caller's to keep.  :meth:`columns`, :attr:`level_torques` and
    :attr:`levels` read the stack's workspace, which the next
    :meth:`TaskStack.compute` overwrites (``levels`` copies it): read them before
    the next tick.
    """

    __slots__ = ("_levels", "_stack", "_ws", "tau")

    def __init__(self, tau: np.ndarray, stack: TaskStack, ws: _Workspace) -> None:
        self.tau = tau  # (N,) total torque, b included
        self._stack = stack
        self._ws = ws
        self._levels: tuple[LevelResult, ...] | None = None

    @property
    def level_torques(self) -> np.ndarray:
        """``(K, N)`` each level's torque tau_k (b excluded), a view valid until the next
        :meth:`TaskStack.compute`."""
        return self._ws.level_tau

    def columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Views of every row's error, activation and acceleration asked for (levels in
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
        self._ws: _Workspace | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.tasks)

    def row_slices(self) -> list[slice]:
        """Each level's rows in the stacked (M,) row order of a result."""
        ends = np.cumsum([t.dim for t in self.tasks]).tolist()
        return [slice(a, b) for a, b in zip([0, *ends[:-1]], ends)]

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
        ws = self._ws
        n = state.n
        if ws is None or ws.n != n:
            ws = self._ws = _Workspace([t.dim for t in self.tasks], n)
        for task, block in zip(self.tasks, ws.blocks):
            task.fill(state, references[task.name], block)
        tau = np.empty(n)
        blended = kernels.stack_torque(
            state.A_inv, state.terms.b, ws.rows, ws.starts, self.singularity_threshold,
            tau, ws.level_tau, ws.ranks,
        )  # fmt: skip
        if blended < 0:
            h = ws.rows[:, n + H]
            raise StackError(
                f"{int(((h > 0.0) & (h < 1.0)).sum())} partly active task rows at once; "
                f"at most {kernels.MAX_BLENDED_ROWS} are blended"
            )
        return StackResult(tau, self, ws)
