"""One run of a sweep, on whichever worker: the offline closed loop of its scenario, and
the row of the results table it makes (its values and its metrics, units in the column
names).  A run that raises or diverges is a row with its ``error``; nothing else is lost.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from arm_control.metrics import clearances, compute_metrics, run_obstacles
from arm_control.offline import run_scenario
from arm_control.rundata import RunData
from arm_sim.scenario import Scenario

__all__ = ["metric_columns", "run_one"]


def _task_columns(prefix: str, tasks: dict[str, Any]) -> dict[str, float]:
    out: dict[str, float] = {}
    for name, m in tasks.items():
        parts = m.get("parts") or {m["unit"].replace(", ", "_").replace(" ", "_"): m}
        for unit, f in parts.items():
            for what in ("rms", "max", "final"):
                out[f"{prefix}{name}_{what}_{unit}"] = float(f[f"{what}_error"])
        settle = m["settle_time_s"]
        out[f"{prefix}{name}_settle_s"] = math.nan if settle is None else float(settle)
    return out


def metric_columns(data: RunData) -> dict[str, float]:
    """What ``analyze`` computes, as flat columns: each task's RMS, largest and final
    error per unit (m, deg) and its settle time (NaN: never), per stack segment where the
    run has more than one; the peak torque and the RMS effort; the least clearance of any
    body and whether it crossed beta; the peak contact force."""
    metrics = compute_metrics(data)
    out = _task_columns("", metrics["tasks"])
    if len(metrics["segments"]) > 1:
        for k, seg in enumerate(metrics["segments"], start=1):
            out.update(_task_columns(f"seg{k}_", seg["tasks"]))
    out["peak_torque_Nm"] = float(np.max(np.abs(data.tau)))
    out["effort_rms_Nm"] = float(np.sqrt(np.mean(np.sum(data.tau**2, axis=1))))
    world = run_obstacles(data)
    if len(world):
        ee, links = clearances(data, world)
        out["clearance_min_m"] = float(min(ee.min(), links.min()))
        out["inside_safety"] = float(out["clearance_min_m"] < world.safety_distance)
    if data.contact_force is not None:
        out["contact_peak_N"] = float(np.max(np.linalg.norm(data.contact_force, axis=1)))
    for i, c in enumerate(("x", "y", "z")[: 3 if data.ee.shape[1] == 6 else 2]):
        out[f"final_ee_{c}_m"] = float(data.ee[-1, i if data.ee.shape[1] == 6 else i + 1])
    return out


def run_one(index: int, scenario: Scenario, duration: float | None) -> dict[str, Any]:
    """The row of one run: ``run``, ``error`` ('' when it ran), ``wall_s`` and the metric
    columns.  Deterministic: the same row on any worker as in series."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"run": index, "error": ""}
    try:
        data = run_scenario(scenario, duration=duration)
        bad = ~np.isfinite(data.q).all(axis=1)
        if bad.any():
            raise FloatingPointError(f"diverged: a non-finite state at t = {data.t[bad][0]:.3f} s")
        row.update(metric_columns(data))
    except Exception as exc:  # a failed run is a result: it is kept with its reason
        row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0][:500]
    row["wall_s"] = time.perf_counter() - t0
    return row
