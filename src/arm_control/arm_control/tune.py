"""Tuning: the least of one metric under a constraint, searched by Optuna over a sweep's
parameters, each trial the offline loop on the sweep's workers.

    python -m arm_control.sweep config/sweeps/q2_gains.yaml --optimize joint_rms_deg \\
        --constraint 'peak_torque_Nm <= 150' --trials 40

The search space is the sweep file's (:func:`search_space`): a grid of numbers becomes
the interval between its least and greatest value (searched on a log scale when it spans
a decade or more), a random range the same range, each element of a list its own
dimension.  Run 0 is the scenario as shipped (its own values), so the summary says what
tuning gained; every trial is a row of the same table as a sweep's, and the best one
under the constraint is written as the same params file.  Optuna's TPE sampler is seeded:
in series (``--workers 0``) the same trials come in the same order every time; with
workers, trials run ``workers`` at a time and the sampler learns from each as it ends.
A trial that fails or misses the constraint teaches the sampler too (a failed trial, or
TPE's constraint handling, ``Trial.set_constraint``).  Pure of ROS: Optuna, and Dask for the workers.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

from arm_control.sweep_runs import run_one
from arm_control.sweep_spec import (
    Constraint,
    Run,
    SweepError,
    SweepSpec,
    apply_values,
    base_value,
    check_runs,
)
from arm_sim.scenario import Scenario

__all__ = ["Dimension", "search_space", "tune", "values_of"]

LOG_SPAN = 10.0  # a positive interval at least this wide (high / low) is searched on a log scale


@dataclass(frozen=True)
class Dimension:
    """One number the tuner chooses: a parameter, or one element of a list parameter,
    in ``[low, high]``; with ``factor``, a factor on the scenario's own value."""

    param: str  # the full parameter name
    element: int | None  # the element of a list value, or None
    low: float
    high: float
    log: bool = False
    factor: bool = False

    @property
    def name(self) -> str:
        return self.param if self.element is None else f"{self.param}[{self.element}]"


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _interval(param, element, values) -> Dimension | None:
    low, high = float(min(values)), float(max(values))
    if low == high:
        return None
    log = low > 0.0 and high / low >= LOG_SPAN
    return Dimension(param, element, low, high, log)


def search_space(spec: SweepSpec, base: Scenario) -> tuple[list[Dimension], dict[str, Any]]:
    """The dimensions the tuner searches, and the template of every swept value (a grid's
    first value, the scenario's value for a random range): elements that no dimension
    covers keep the template's.  A grid of anything but numbers, or of lists of unequal
    length, is refused: the tuner searches numbers."""
    dims: list[Dimension] = []
    template: dict[str, Any] = {}
    problems = []
    for name, values in spec.grid.items():
        if all(_number(v) for v in values):
            template[name] = float(values[0])
            d = _interval(name, None, values)
            dims += [d] if d else []
        elif all(isinstance(v, list) and v and all(_number(x) for x in v) for v in values) and (
            len({len(v) for v in values}) == 1
        ):
            template[name] = [float(x) for x in values[0]]
            for i in range(len(values[0])):
                d = _interval(name, i, [v[i] for v in values])
                dims += [d] if d else []
        else:
            problems.append(
                f"sweep.grid.{name}: the tuner searches numbers (or lists of numbers of one "
                f"length), got {values!r}"
            )
    for name, r in spec.ranges.items():
        own = base_value(base, name)
        if "factor" in r:
            lo, hi = (float(f) for f in r["factor"])
            if isinstance(own, list):
                template[name] = [float(x) for x in own]
                dims += [Dimension(name, i, lo, hi, factor=True) for i in range(len(own))]
            elif _number(own):
                template[name] = float(own)
                dims.append(Dimension(name, None, lo, hi, factor=True))
            else:
                problems.append(f"sweep.random.ranges.{name}: a factor needs the scenario's value")
        elif isinstance(r["low"], list):
            template[name] = [float(x) for x in r["low"]]
            for i, (a, b) in enumerate(zip(r["low"], r["high"])):
                d = _interval(name, i, [a, b])
                dims += [d] if d else []
        else:
            template[name] = float(r["low"])
            d = _interval(name, None, [r["low"], r["high"]])
            dims += [d] if d else []
    if not dims and not problems:
        problems.append("sweep: nothing for the tuner to search (every range is one value)")
    if problems:
        raise SweepError(f"{spec.path}: " + f"\n{spec.path}: ".join(problems))
    return dims, template


def values_of(dims: list[Dimension], template: dict[str, Any], chosen: dict[str, float]):
    """The swept values of one trial, by full name, from the numbers ``chosen`` (by
    :attr:`Dimension.name`)."""
    values = {k: (list(v) if isinstance(v, list) else v) for k, v in template.items()}
    for d in dims:
        x = float(chosen[d.name])
        own = values[d.param] if d.element is None else values[d.param][d.element]
        x = own * x if d.factor else x
        if d.element is None:
            values[d.param] = x
        else:
            values[d.param][d.element] = x
    return values


def _shipped(base: Scenario, names) -> dict[str, Any]:
    return {n: base_value(base, n) for n in names}


def violation(constraint: Constraint | None, row: dict) -> float:
    """How far a row misses the constraint (<= 0: met; a run without the column, or one
    that failed, misses it by 1)."""
    if constraint is None:
        return 0.0
    value = row.get(constraint.column)
    if not _number(value):
        return 1.0
    gap = value - constraint.bound if constraint.op in ("<=", "<") else constraint.bound - value
    return float(gap) if gap != 0.0 or constraint.op in ("<=", ">=") else 1e-12


def tune(
    spec: SweepSpec,
    keep,
    minimize: str,
    constraint: Constraint | None,
    trials: int,
    workers: int | None = None,
    scheduler: str | None = None,
    seed: int | None = None,
) -> None:
    """Run the shipped scenario (run 0) and ``trials`` trials chosen by Optuna's TPE,
    handing each row to ``keep(run, row)`` as it ends.  ``workers`` 0: in series here."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    base = spec.base()
    dims, template = search_space(spec, base)
    corners = [
        Run(1, values_of(dims, template, {d.name: d.low for d in dims})),
        Run(2, values_of(dims, template, {d.name: d.high for d in dims})),
    ]
    check_runs(spec, corners, base)  # both ends of every dimension, before any run
    sampler = optuna.samplers.TPESampler(seed=spec.seed if seed is None else seed)
    study = optuna.create_study(direction="minimize", sampler=sampler)

    def suggest():
        trial = study.ask()
        chosen = {d.name: trial.suggest_float(d.name, d.low, d.high, log=d.log) for d in dims}
        return trial, values_of(dims, template, chosen)

    def tell(trial, row) -> None:
        if constraint is not None:  # feasible at or below 0: TPE learns where it is met
            trial.set_constraint(str(constraint), violation(constraint, row))
        value = row.get(minimize)
        if row.get("error") or not _number(value):
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
        else:
            study.tell(trial, float(value))

    keep(Run(0, _shipped(base, template)), run_one(0, base, spec.duration))
    if workers == 0:
        for k in range(1, trials + 1):
            trial, values = suggest()
            row = run_one(k, apply_values(base, values), spec.duration)
            tell(trial, row)
            keep(Run(k, values), row)
        return
    _on_dask(base, spec, suggest, tell, keep, trials, workers, scheduler)


def _on_dask(base, spec, suggest, tell, keep, trials, workers, scheduler) -> None:
    import logging

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler, timeout="30s")
    else:
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
            dashboard_address=None, silence_logs=logging.ERROR,
        )  # fmt: skip
        client = Client(cluster)
    width = max(1, sum(client.nthreads().values()))
    pending: dict = {}
    asked = 0

    def submit():
        nonlocal asked
        asked += 1
        trial, values = suggest()
        f = client.submit(run_one, asked, apply_values(base, values), spec.duration, pure=False)
        pending[f] = (trial, Run(asked, values))
        return f

    try:
        flow = as_completed([submit() for _ in range(min(width, trials))])
        for f in flow:
            trial, run = pending.pop(f)
            row = f.result()
            tell(trial, row)
            keep(run, row)
            if asked < trials:
                flow.add(submit())
    except KeyboardInterrupt:
        client.cancel(list(pending))
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
