"""The time series of one run, offline or read back from a bag."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["RunData"]


@dataclass
class RunData:
    """Time series of one run (offline or read back from a bag), K samples."""

    t: np.ndarray  # (K,) [s]
    q: np.ndarray  # (K, N) [rad]
    qd: np.ndarray  # (K, N) [rad/s]
    tau: np.ndarray  # (K, N) torque applied over [t_k, t_k+1) [N m]
    ee: np.ndarray  # (K, 3) theta, x, y of the end effector
    setpoint: dict[str, np.ndarray] = field(
        default_factory=dict
    )  # coord -> (K, 3) pos, vel, acc (NaN: none)
    task_errors: dict[str, np.ndarray] = field(default_factory=dict)  # task -> (K, m) X_des - X
    activation: dict[str, np.ndarray] = field(default_factory=dict)  # task -> (K, m)
    task_stack: tuple[str, ...] = ()
    params: dict[str, dict[str, Any]] = field(default_factory=dict)  # per node
