"""The one state object of a control tick: everything derived from (q, qd), computed once."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from arm_msgs_py.names import coordinate_names, joint_names
from arm_sim.kernels import spd_inverse
from arm_sim.model import ArmTerms
from arm_sim.robot_model import RobotModel

__all__ = ["ControlState", "coordinate_names", "joint_names"]


class ControlState(NamedTuple):
    """q, qd and the model terms of one tick (read-only arrays), plus ``A^-1``.

    Tasks read it and never own state.  ``terms.J`` rows are [theta, x, y].
    """

    t: float
    terms: ArmTerms
    A_inv: np.ndarray  # (N, N)

    @classmethod
    def compute(
        cls, arm: RobotModel, t: float, q, qd, out: tuple[ArmTerms, np.ndarray] | None = None
    ) -> ControlState:
        """The state of (q, qd) at time t.  ``out`` (from :meth:`workspace`) is filled in
        place instead of allocating: the per-tick path, valid until the next call."""
        if out is None:
            terms, A_inv = arm.terms(q, qd), np.empty((arm.n, arm.n))
        else:
            terms, A_inv = arm.terms(q, qd, out[0]), out[1]
        if not spd_inverse(terms.A, A_inv):
            raise np.linalg.LinAlgError("mass matrix is not positive definite")
        if out is None:
            A_inv.flags.writeable = False
        return cls(float(t), terms, A_inv)

    @staticmethod
    def workspace(arm: RobotModel) -> tuple[ArmTerms, np.ndarray]:
        """The arrays :meth:`compute` fills when given them as ``out``."""
        return arm.new_terms(), np.empty((arm.n, arm.n))

    @property
    def q(self) -> np.ndarray:
        return self.terms.q

    @property
    def qd(self) -> np.ndarray:
        return self.terms.qd

    @property
    def n(self) -> int:
        return self.terms.q.shape[0]
