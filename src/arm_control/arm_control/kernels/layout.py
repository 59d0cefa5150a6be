"""The layout of a task row: ``[ J (N) | J-dot qd | Xdd_ref | X_des - X | activation h ]``
(the offsets past the N Jacobian columns), and the stack's numerical threshold."""

from __future__ import annotations

JDQ, ACC, ERR, H = 0, 1, 2, 3  # column offsets after the N Jacobian columns
NULL_FRACTION = 1e-6  # projector directions below this fraction of eps leave it
