"""The one state object of a control tick: everything derived from (q, qd), computed once."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from arm_msgs_py.names import coordinate_names, joint_names
from arm_sim.model import ArmTerms, PlanarArm

__all__ = ["ControlState", "coordinate_names", "joint_names"]


class ControlState(NamedTuple):
    """q, qd and the model terms of one tick (read-only arrays), plus ``A^-1``.

    Tasks read it and never own state.  ``terms.J`` rows are [theta, x, y].
    """

    t: float
    terms: ArmTerms
    A_inv: np.ndarray  # (N, N)

    @classmethod
    def compute(cls, arm: PlanarArm, t: float, q, qd) -> ControlState:
        terms = arm.terms(q, qd)
        A_inv = np.linalg.inv(terms.A)
        A_inv.flags.writeable = False
        return cls(float(t), terms, A_inv)

    @property
    def q(self) -> np.ndarray:
        return self.terms.q

    @property
    def qd(self) -> np.ndarray:
        return self.terms.qd

    @property
    def n(self) -> int:
        return self.terms.q.shape[0]
