"""A sweep file: the scenario, the parameters to vary and how, checked as a whole.

    sweep:
      scenario: ../scenarios/q2_joint_space.yaml   # relative to this file
      params: []                                   # overlays, as bringup --params
      duration: 3.0                                # sim s (default: the scenario's)
      grid:                                        # every combination of these lists
        controller.tasks.joint.kp: [100.0, 400.0, 1600.0]
        controller.tasks.joint.kd: [20.0, 40.0, 80.0]
      random:                                      # samples drawn with a seed
        samples: 8
        seed: 1
        ranges:
          controller.arm.link_masses: {factor: [0.9, 1.1]}   # each element x U(0.9, 1.1)
          trajectory.times: {low: [0.0, 1.0], high: [0.0, 3.0]}
      metrics: [joint_rms_rad, peak_torque_Nm]      # the columns to keep (default: all)
      objective: {minimize: joint_rms_rad, constraint: "peak_torque_Nm <= 150"}
      pareto: [joint_rms_deg, effort_rms_Nm]        # two metrics: their front (the plots)

A parameter is named as in a params file, with its node first
(``controller.tasks.joint.kp``, ``trajectory.times``), or without one for the ``/**``
section (``arm.link_masses``).  Every combination is built into a scenario and checked
by the nodes' parameter tables before anything runs: :func:`check_runs` reports every
problem at once.  Pure: numpy and yaml.
"""

from __future__ import annotations

import itertools
import math
import operator
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from arm_msgs_py.paramspec import ParamError, did_you_mean
from arm_sim.scenario import Scenario, check_scenario, load_scenario

__all__ = [
    "Constraint",
    "Run",
    "SweepError",
    "SweepSpec",
    "apply_values",
    "check_runs",
    "expand",
    "load_sweep",
]

NODES = ("simulator", "controller", "trajectory", "bringup")
KEYS = {"scenario", "params", "duration", "grid", "random", "metrics", "objective", "pareto"}


class SweepError(ParamError):
    """A sweep file that cannot run: every problem, one a line."""


_OPS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}


@dataclass(frozen=True)
class Constraint:
    """``COLUMN OP NUMBER`` (``clearance_min_m >= 0.1``): what a run must meet."""

    column: str
    op: str
    bound: float

    @classmethod
    def parse(cls, text: str) -> Constraint:
        m = re.fullmatch(r"\s*([A-Za-z_][\w]*)\s*(<=|>=|<|>)\s*([-+0-9.eE]+)\s*", str(text))
        if not m:
            raise SweepError(
                f"constraint {text!r}: expected 'COLUMN OP NUMBER', OP one of {list(_OPS)} "
                "(e.g. 'clearance_min_m >= 0.1')"
            )
        bound = float(m.group(3))
        if not math.isfinite(bound):
            raise SweepError(f"constraint {text!r}: the bound must be finite")
        return cls(m.group(1), m.group(2), bound)

    def met(self, row: dict[str, Any]) -> bool:
        value = row.get(self.column)
        if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
            return False
        return bool(_OPS[self.op](value, self.bound))

    def __str__(self) -> str:
        return f"{self.column} {self.op} {self.bound:g}"


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its index and the values it sets, by full name."""

    index: int
    values: dict[str, Any]

    @property
    def key(self) -> str:
        """What identifies the run in a results file (its index and values)."""
        return f"{self.index}:" + yaml.safe_dump(self.values, sort_keys=True).strip()


@dataclass
class SweepSpec:
    path: Path
    scenario: Path
    params: tuple[Path, ...] = ()
    duration: float | None = None
    grid: dict[str, list] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    ranges: dict[str, dict] = field(default_factory=dict)
    metrics: tuple[str, ...] = ()
    minimize: str | None = None
    constraint: Constraint | None = None
    pareto: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """The swept parameters, the grid's first."""
        return (*self.grid, *(n for n in self.ranges if n not in self.grid))

    def base(self) -> Scenario:
        """The scenario with its overlays, before any swept value."""
        return load_scenario(self.scenario, *self.params)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read a sweep file; the shape of every entry is checked (the values are checked
    against the nodes by :func:`check_runs`)."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise SweepError(f"{path}: cannot read the sweep file ({exc.strerror})") from exc
    except yaml.YAMLError as exc:
        raise SweepError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("sweep"), dict):
        raise SweepError(f"{path}: expected a mapping 'sweep:' with scenario, grid and/or random")
    body = doc["sweep"]
    problems = [
        f"sweep: unknown key {k!r}{did_you_mean(str(k), KEYS)}; the keys are {sorted(KEYS)}"
        for k in body
        if k not in KEYS
    ]
    where = path.parent

    def file(p) -> Path:
        q = Path(str(p))
        return q if q.is_absolute() else (where / q)

    if "scenario" not in body:
        problems.append("sweep.scenario: the scenario file to run is missing")
    scenario = file(body.get("scenario", ""))
    params = tuple(file(p) for p in (body.get("params") or []))
    for p in (scenario, *params):
        if "scenario" in body and not p.is_file():
            problems.append(f"{p}: no such file")
    duration = body.get("duration")
    if duration is not None and not (
        isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0
    ):
        problems.append(f"sweep.duration: a finite number of seconds > 0, got {duration!r}")
    grid = body.get("grid") or {}
    if not isinstance(grid, dict):
        problems.append("sweep.grid: a mapping of parameter names to lists of values")
        grid = {}
    for name, values in grid.items():
        if not isinstance(values, list) or not values:
            problems.append(f"sweep.grid.{name}: a non-empty list of values, got {values!r}")
    rnd = body.get("random") or {}
    samples, seed, ranges = 0, 0, {}
    if rnd:
        samples, seed = rnd.get("samples", 0), rnd.get("seed", 0)
        ranges = rnd.get("ranges") or {}
        if not isinstance(samples, int) or samples < 1:
            problems.append(f"sweep.random.samples: a whole number >= 1, got {samples!r}")
            samples = 0
        if not isinstance(seed, int) or seed < 0:
            problems.append(f"sweep.random.seed: a whole number >= 0, got {seed!r}")
            seed = 0
        if not isinstance(ranges, dict) or not ranges:
            problems.append("sweep.random.ranges: a mapping of parameter names to ranges")
            ranges = {}
        for name, r in ranges.items():
            problems += _range_problems(name, r)
    if not grid and not ranges:
        problems.append("sweep: nothing to vary: give a grid, random ranges, or both")
    both = sorted(set(grid) & set(ranges))
    if both:
        problems.append(f"sweep: {both} are both in the grid and in the random ranges")
    metrics = body.get("metrics") or []
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        problems.append(f"sweep.metrics: a list of column names, got {metrics!r}")
        metrics = []
    objective = body.get("objective") or {}
    minimize = constraint = None
    if objective:
        unknown = sorted(set(objective) - {"minimize", "constraint"})
        if unknown:
            problems.append(f"sweep.objective: unknown keys {unknown}; use minimize, constraint")
        minimize = objective.get("minimize")
        if minimize is not None and not isinstance(minimize, str):
            problems.append(f"sweep.objective.minimize: a column name, got {minimize!r}")
        if objective.get("constraint") is not None:
            try:
                constraint = Constraint.parse(objective["constraint"])
            except SweepError as exc:
                problems.append(f"sweep.objective.{exc}")
    pareto = body.get("pareto") or []
    if not (
        isinstance(pareto, list)
        and len(pareto) in (0, 2)
        and all(isinstance(m, str) for m in pareto)
    ):
        problems.append(f"sweep.pareto: two column names, got {pareto!r}")
        pareto = []
    if problems:
        raise SweepError("\n".join(f"{path}: {p}" for p in problems))
    return SweepSpec(
        path=path, scenario=scenario, params=params,
        duration=None if duration is None else float(duration),
        grid={str(k): list(v) for k, v in grid.items()}, samples=samples, seed=seed,
        ranges={str(k): dict(v) for k, v in ranges.items()}, metrics=tuple(metrics),
        minimize=minimize, constraint=constraint, pareto=tuple(pareto),
    )  # fmt: skip


def _range_problems(name: str, r: Any) -> list[str]:
    where = f"sweep.random.ranges.{name}"
    if not isinstance(r, dict) or not (set(r) == {"low", "high"} or set(r) == {"factor"}):
        return [f"{where}: {{low: L, high: H}} or {{factor: [F1, F2]}}, got {r!r}"]
    if "factor" in r:
        f = r["factor"]
        ok = isinstance(f, list) and len(f) == 2 and all(_finite(v) and v > 0 for v in f)
        return [] if ok and f[0] <= f[1] else [f"{where}.factor: [F1, F2], 0 < F1 <= F2"]
    low, high = r["low"], r["high"]
    if isinstance(low, list) != isinstance(high, list) or (
        isinstance(low, list) and len(low) != len(high)
    ):
        return [f"{where}: low and high must be two numbers or two lists of one length"]
    pairs = zip(low, high) if isinstance(low, list) else [(low, high)]
    if not all(_finite(a) and _finite(b) and a <= b for a, b in pairs):
        return [f"{where}: finite numbers with low <= high, got {low!r} and {high!r}"]
    return []


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _draw(rng: np.random.Generator, r: dict, base: Any) -> Any:
    if "factor" in r:
        lo, hi = r["factor"]
        if isinstance(base, list):
            return [float(b) * float(rng.uniform(lo, hi)) for b in base]
        return float(base) * float(rng.uniform(lo, hi))
    if isinstance(r["low"], list):
        return [float(rng.uniform(a, b)) for a, b in zip(r["low"], r["high"])]
    return float(rng.uniform(r["low"], r["high"]))


def split_name(name: str) -> tuple[str | None, str]:
    """``controller.tasks.joint.kp`` -> (``controller``, ``tasks.joint.kp``);
    ``arm.link_masses`` -> (None: the ``/**`` section, ``arm.link_masses``)."""
    head, _, rest = name.partition(".")
    return (head, rest) if head in NODES and rest else (None, name)


def base_value(base: Scenario, name: str) -> Any:
    node, param = split_name(name)
    return base.params(node)[param] if node else base.common.get(param)


def expand(spec: SweepSpec, base: Scenario | None = None) -> list[Run]:
    """Every run: each grid point with each random sample (the samples are drawn once, in
    order, from ``random.seed``, so grid points share them)."""
    base = spec.base() if base is None else base
    points = [dict(zip(spec.grid, combo)) for combo in itertools.product(*spec.grid.values())]
    rng = np.random.default_rng(spec.seed)
    draws = [
        {n: _draw(rng, r, base_value(base, n)) for n, r in spec.ranges.items()}
        for _ in range(spec.samples)
    ] or [{}]
    return [Run(k, {**p, **d}) for k, (p, d) in enumerate(itertools.product(points, draws))]


def apply_values(base: Scenario, values: dict[str, Any]) -> Scenario:
    """The scenario of one run: each value in its node's section, or under ``/**``."""
    scen = Scenario(dict(base.common), {n: dict(v) for n, v in base.sections.items()})
    for name, value in values.items():
        node, param = split_name(name)
        if node is None:
            scen.common[param] = value
        else:
            scen.sections.setdefault(node, {})[param] = value
    return scen


def check_runs(spec: SweepSpec, runs: list[Run], base: Scenario | None = None) -> None:
    """Every run's scenario through the nodes' tables; every problem at once (each said
    once, with the runs it is in), or nothing."""
    base = spec.base() if base is None else base
    problems: dict[str, list[int]] = {}
    for name in spec.names:
        node, param = split_name(name)
        if node is None:
            shadow = sorted(n for n, v in base.sections.items() if param in v)
            if shadow:
                problems.setdefault(
                    f"{name}: the scenario sets it in {shadow}, which overrides /**: name it "
                    f"{shadow[0]}.{name}",
                    [],
                )
    for run in runs:
        try:
            check_scenario(apply_values(base, run.values), required=("simulator", "controller"))
        except ParamError as exc:
            for line in str(exc).splitlines():
                problems.setdefault(line, []).append(run.index)
    if problems:
        lines = []
        for text, idx in problems.items():
            where = "" if not idx else f" (run {idx[0]})" if len(idx) == 1 else ""
            if len(idx) > 1:
                where = f" ({len(idx)} runs, the first {idx[0]})"
            lines.append(text + where)
        raise SweepError(f"{spec.path}: refused before any run:\n" + "\n".join(lines))
