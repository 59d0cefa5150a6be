"""The time series of one run, offline or read back from a bag."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["RunData", "Segment"]


@dataclass
class Segment:
    """A stretch of a run with one controller configuration: from ``start`` to the next
    segment's start (the last one to the end of the run) [s]."""

    start: float
    task_stack: tuple[str, ...]
    controller: dict[str, Any]  # the controller's parameters in this stretch


@dataclass
class RunData:
    """Time series of one run (offline or read back from a bag), K samples."""

    t: np.ndarray  # (K,) [s]
    q: np.ndarray  # (K, N) [rad]
    qd: np.ndarray  # (K, N) [rad/s]
    tau: np.ndarray  # (K, N) torque applied over [t_k, t_k+1) [N m]
    ee: np.ndarray  # (K, m) the end effector's coordinates: theta, x, y (or x, y, z, rx, ry, rz)
    setpoint: dict[str, np.ndarray] = field(
        default_factory=dict
    )  # coord -> (K, 3) pos, vel, acc (NaN: none)
    task_errors: dict[str, np.ndarray] = field(default_factory=dict)  # task -> (K, m) X_des - X
    activation: dict[str, np.ndarray] = field(default_factory=dict)  # task -> (K, m)
    task_stack: tuple[str, ...] = ()
    params: dict[str, dict[str, Any]] = field(default_factory=dict)  # per node, at the start
    # each task's coordinates, in the rows of task_errors (None: unnamed)
    task_coordinates: dict[str, tuple[str, ...]] = field(default_factory=dict)
    # the controller's configurations in time order (empty: one, params["controller"])
    segments: list[Segment] = field(default_factory=list)
    # where the configuration came from (the scenario files, the bag's /arm/configuration)
    configured_by: str = ""
    # (K, 2) the net force of the obstacles on the arm [N] (the MuJoCo engine's contacts;
    # zero out of contact), None where the run had no contacts to report (native engine)
    contact_force: np.ndarray | None = None

    def stack_segments(self) -> list[Segment]:
        """The run's segments, at least one."""
        if self.segments:
            return self.segments
        return [
            Segment(float(self.t[0]), tuple(self.task_stack), self.params.get("controller", {}))
        ]

    def segment_mask(self, k: int) -> np.ndarray:
        """(K,) the samples of segment ``k``."""
        segs = self.stack_segments()
        end = segs[k + 1].start if k + 1 < len(segs) else np.inf
        return (self.t >= segs[k].start - 1e-12) & (self.t < end - 1e-12)
