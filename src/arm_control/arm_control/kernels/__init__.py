"""The compiled numeric core of the controller: task rows, damped inverses, the stack.

Each task writes its rows into one block of a ``(M, N + 4)`` array (M rows
over all levels, N joints) with the columns

    [ J (N) | J-dot qd | Xdd_ref | X_des - X | activation h ]

(:data:`JDQ`, :data:`ACC`, :data:`ERR`, :data:`H` are the offsets past N), and
:func:`stack_torque` runs the prioritised recursion of :mod:`arm_control.stack`
over those rows.  ``Xdd_ref`` is the acceleration an equality row asks for, or
the least one an inequality (barrier) row allows; ``h`` is written by the
stack: 1 for a row in the hierarchy, 0 for a barrier row it left out.  These functions are the one implementation of each formula;
the task classes and :class:`~arm_control.stack.TaskStack` validate and call
them.  Only numpy and numba (through :func:`arm_sim.jit.njit`) are used.

The kernels live in one module per concern: :mod:`.linalg` (damped inverses),
:mod:`.stack`, :mod:`.limits`, :mod:`.trajectories`; each task's rows beside its
task (:mod:`arm_control.tasks.joint_rows` and the others).  This package names the
layout and the stack's kernels.
"""

from __future__ import annotations

from arm_control.kernels.layout import ACC, ERR, JDQ, NULL_FRACTION, H
from arm_control.kernels.limits import limit_levels
from arm_control.kernels.linalg import (
    damped_inverse,
    damped_pinv_psd,
    projector_inverse,
    smoothstep,
    symmetric_eigen,
)
from arm_control.kernels.stack import stack_torque
from arm_control.kernels.trajectories import sample_piecewise

__all__ = [
    "ACC",
    "ERR",
    "H",
    "JDQ",
    "NULL_FRACTION",
    "damped_inverse",
    "damped_pinv_psd",
    "limit_levels",
    "projector_inverse",
    "sample_piecewise",
    "smoothstep",
    "stack_torque",
    "symmetric_eigen",
]
