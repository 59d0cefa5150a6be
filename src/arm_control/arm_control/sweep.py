"""sweep: many offline runs of one scenario, its parameters varied, on Dask.

    ros2 run arm_control sweep config/sweeps/q2_gains.yaml [--out DIR] [--workers N]
    python -m arm_control.sweep SWEEP.yaml --scheduler tcp://HOST:8786 --resume

The sweep file (:mod:`arm_control.sweep_spec`) names the scenario, the parameters to
vary (a grid, random samples, or both) and the metrics to keep.  Every run is checked
by the nodes' parameter tables before any starts.  Each run is the offline closed loop
on a Dask worker (a ``LocalCluster`` of one process per core by default, or the cluster
of ``--scheduler``): the same row, bit for bit, as in series.  Into ``DIR`` (default:
``bags/sweeps/<sweep>``) go ``runs.jsonl`` (a line per finished run, as it finishes:
Ctrl-C keeps them, ``--resume`` runs only the missing ones), ``runs.parquet`` and
``runs.csv`` (a row per run, its values and metrics, units in the names), the plots
(:mod:`arm_control.sweep_plots`), ``summary.txt`` and, with an objective, ``best.yaml``:
the best run's values as a params file for ``bringup --params``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from arm_control.sweep_runs import run_one
from arm_control.sweep_spec import (
    Constraint,
    Run,
    SweepError,
    SweepSpec,
    apply_values,
    check_runs,
    expand,
    load_sweep,
    split_name,
)
from arm_msgs_py.paramspec import did_you_mean

__all__ = ["Results", "best_run", "best_params", "main", "run_sweep", "run_tuning"]


class Progress:
    """Runs done and left, failures and the time to go, on one line of stderr."""

    def __init__(self, total: int, done: int = 0, stream=sys.stderr) -> None:
        self.total, self.done, self.failed = total, done, 0
        self.start, self.start_done, self.stream = time.monotonic(), done, stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.shown = -1

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += bool(row.get("error"))
        step = max(1, self.total // 10)
        if self.tty or self.done == self.total or self.done // step != self.shown:
            self.shown = self.done // step
            self.stream.write(("\r" if self.tty else "") + self.line() + ("" if self.tty else "\n"))
            self.stream.flush()

    def line(self) -> str:
        left = self.total - self.done
        ran = self.done - self.start_done
        rate = ran / max(time.monotonic() - self.start, 1e-9)
        eta = f", about {left / rate:.0f} s to go" if ran and left else ""
        bar = "#" * round(20 * self.done / max(self.total, 1))
        failed = f", {self.failed} failed" if self.failed else ""
        return f"[{bar:<20}] {self.done}/{self.total} runs, {left} left{failed}{eta}"

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")


def _finished(path: Path) -> dict[str, dict]:
    """The rows ``runs.jsonl`` holds, by run key (a line cut by a kill is dropped)."""
    rows: dict[str, dict] = {}
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        rows[row["key"]] = row
    return rows


class Results:
    """The rows of a sweep by run key, each also a line of ``runs.jsonl`` as it finishes
    (so Ctrl-C keeps them), with the progress line."""

    def __init__(self, out: Path, resume: bool, progress_stream=sys.stderr) -> None:
        out.mkdir(parents=True, exist_ok=True)
        log = out / "runs.jsonl"
        self.done = _finished(log) if resume else {}
        if not resume and log.exists():
            log.unlink()
        self.stream = progress_stream
        self.progress = Progress(0, 0, progress_stream)
        self._sink = log.open("a")

    def expect(self, total: int, done: int = 0) -> None:
        """The runs the progress line counts: ``total``, ``done`` of them before."""
        self.progress = Progress(total, done, self.stream)

    def keep(self, run: Run, row: dict) -> None:
        full = {"key": run.key, "values": run.values, **row}
        self.done[run.key] = full
        self._sink.write(json.dumps(full, allow_nan=True) + "\n")
        self._sink.flush()
        self.progress.update(row)

    def close(self) -> None:
        self.progress.close()
        self._sink.close()


def run_sweep(
    spec: SweepSpec,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress_stream=sys.stderr,
) -> tuple[list[dict], bool]:
    """Run every run of ``spec`` not yet in ``out`` (with ``resume``) and return the rows of
    all, in run order, and whether every run finished (False after Ctrl-C).  ``workers``
    0 runs in series in this process."""
    base = spec.base()
    runs = expand(spec, base)
    check_runs(spec, runs, base)
    results = Results(out, resume, progress_stream)
    todo = [r for r in runs if r.key not in results.done]
    results.expect(len(runs), len(runs) - len(todo))
    complete = True
    try:
        if workers == 0:
            for run in todo:
                results.keep(run, run_one(run.index, apply_values(base, run.values), spec.duration))
        elif todo:
            _on_dask(todo, base, spec, results.keep, workers, scheduler)
    except KeyboardInterrupt:
        complete = False
    finally:
        results.close()
    rows = [results.done[r.key] for r in runs if r.key in results.done]
    return rows, complete


def run_tuning(
    spec: SweepSpec,
    out: Path,
    minimize: str,
    constraint: Constraint | None,
    trials: int,
    workers: int | None = None,
    scheduler: str | None = None,
    seed: int | None = None,
    progress_stream=sys.stderr,
) -> tuple[list[dict], bool]:
    """The shipped scenario and ``trials`` trials of :func:`arm_control.tune.tune`; their
    rows in run order (run 0: as shipped) and whether every trial finished."""
    from arm_control.tune import tune

    results = Results(out, False, progress_stream)
    results.expect(trials + 1)
    complete = True
    try:
        tune(spec, results.keep, minimize, constraint, trials, workers, scheduler, seed)
    except KeyboardInterrupt:
        complete = False
    finally:
        results.close()
    rows = sorted(results.done.values(), key=lambda r: r["run"])
    return rows, complete


def _on_dask(todo, base, spec, keep, workers, scheduler) -> None:
    import logging

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler, timeout="30s")
    else:
        n = workers or os.cpu_count() or 1
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.ERROR,
        )  # fmt: skip
        client = Client(cluster)
    futures = {}
    try:
        for run in todo:
            scen = apply_values(base, run.values)
            f = client.submit(run_one, run.index, scen, spec.duration, pure=False)
            futures[f] = run
        for f in as_completed(futures):
            keep(futures[f], f.result())
    except KeyboardInterrupt:
        client.cancel(list(futures))
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def best_run(rows: list[dict], minimize: str, constraint: Constraint | None) -> dict | None:
    """The run with the least ``minimize`` among those that ran and meet ``constraint``."""
    ok = [
        r for r in rows
        if not r.get("error") and isinstance(r.get(minimize), (int, float))
        and math.isfinite(r[minimize]) and (constraint is None or constraint.met(r))
    ]  # fmt: skip
    return min(ok, key=lambda r: (r[minimize], r["run"])) if ok else None


def best_params(row: dict) -> dict:
    """A run's values as a params file (``node: ros__parameters:``, nested names)."""
    doc: dict[str, Any] = {}
    for name, value in row["values"].items():
        node, param = split_name(name)
        branch = doc.setdefault(node or "/**", {"ros__parameters": {}})["ros__parameters"]
        *path, leaf = param.split(".")
        for key in path:
            branch = branch.setdefault(key, {})
        branch[leaf] = value
    return doc


def write_tables(rows: list[dict], spec: SweepSpec, out: Path) -> list[Path]:
    """``runs.parquet`` and ``runs.csv``: run, error, the swept values, the metrics."""
    import csv

    import pyarrow as pa
    import pyarrow.parquet as pq

    metrics = _metric_names(rows, spec)
    columns = ["run", "error", *spec.names, *metrics, "wall_s"]
    table_rows = [
        {
            "run": r["run"], "error": r.get("error", ""),
            **{n: r["values"].get(n) for n in spec.names},
            **{m: r.get(m, math.nan) for m in metrics}, "wall_s": r.get("wall_s"),
        }
        for r in rows
    ]  # fmt: skip
    pq.write_table(pa.Table.from_pylist(table_rows), out / "runs.parquet")
    with (out / "runs.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in table_rows:
            w.writerow([json.dumps(r[c]) if isinstance(r[c], list) else r[c] for c in columns])
    return [out / "runs.parquet", out / "runs.csv"]


def _metric_names(rows: list[dict], spec: SweepSpec) -> list[str]:
    seen: dict[str, None] = {}
    for r in rows:
        for k in r:
            if k not in ("key", "values", "run", "error", "wall_s"):
                seen.setdefault(k, None)
    return [m for m in spec.metrics if m in seen] if spec.metrics else list(seen)


def summary(
    rows: list[dict], spec: SweepSpec, minimize, constraint, complete: bool, tuned: bool = False
) -> str:
    failed = [r for r in rows if r.get("error")]
    what = f"run 0 as shipped and {len(rows) - 1} trials" if tuned else f"{len(rows)} runs"
    lines = [f"{what} of {spec.scenario.name}, {len(failed)} failed"]
    if not complete:
        lines.append("stopped before the end: --resume runs the missing ones")
    for r in failed[:5]:
        lines.append(f"  run {r['run']}: {r['error']}")
    columns = set(_metric_names(rows, SweepSpec(spec.path, spec.scenario)))
    for m in spec.metrics:
        if columns and m not in columns:
            lines.append(f"metric {m!r} is not a column{did_you_mean(m, columns)}")
    if minimize:
        best = best_run(rows, minimize, constraint)
        under = f" with {constraint}" if constraint else ""
        if best is None:
            lines.append(f"no run has a finite {minimize}{under}")
        else:
            values = ", ".join(f"{k} = {v}" for k, v in best["values"].items())
            lines.append(
                f"best {minimize}{under}: run {best['run']}, {best[minimize]:.6g} ({values})"
            )
        shipped = next((r for r in rows if r["run"] == 0), None) if tuned else None
        if shipped is not None and best is not None:
            own = shipped.get(minimize, math.nan)
            met = "meets" if constraint is None or constraint.met(shipped) else "misses"
            gain = f", {100 * (1 - best[minimize] / own):.1f} % less" if own else ""
            lines.append(
                f"as shipped (run 0): {minimize} {own:.6g}, {met} the constraint; tuned{gain}"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="sweep", description="Offline runs of a scenario with its parameters varied, on Dask."
    )
    parser.add_argument("sweep", help="the sweep file (config/sweeps/*.yaml)")
    parser.add_argument(
        "--out", default=None, help="results directory (default: bags/sweeps/<name>)"
    )
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: one per core; 0: in series here)")  # fmt: skip
    parser.add_argument("--scheduler", default=None, help="a Dask scheduler, tcp://HOST:8786")
    parser.add_argument("--resume", action="store_true", help="run only what DIR lacks")
    parser.add_argument(
        "--minimize", default=None, help="the column to minimize (the file's objective)"
    )
    parser.add_argument("--constraint", default=None, help="e.g. 'clearance_min_m >= 0.1'")
    parser.add_argument("--no-plots", action="store_true", help="tables and summary only")
    parser.add_argument("--optimize", default=None, metavar="COLUMN",
                        help="tune: search the sweep's parameters for the least COLUMN (Optuna)")  # fmt: skip
    parser.add_argument("--trials", type=int, default=40, help="--optimize: trials (default 40)")
    parser.add_argument("--seed", type=int, default=None,
                        help="--optimize: the sampler's seed (default: the file's random.seed)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 0:
        parser.error("--workers: 0 (in series) or more")
    if args.optimize and args.trials < 1:
        parser.error("--trials: 1 or more")
    if args.optimize and args.resume:
        parser.error("--resume continues a sweep; a tuning run starts over")
    try:
        spec = load_sweep(args.sweep)
        constraint = Constraint.parse(args.constraint) if args.constraint else spec.constraint
    except SweepError as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return 2
    minimize = args.optimize or args.minimize or spec.minimize
    stem = spec.path.stem + ("_tuned" if args.optimize else "")
    out = Path(args.out) if args.out else Path("bags") / "sweeps" / stem
    try:
        if args.optimize:
            rows, complete = run_tuning(
                spec, out, minimize, constraint, args.trials, args.workers, args.scheduler,
                args.seed,
            )  # fmt: skip
        else:
            rows, complete = run_sweep(spec, out, args.workers, args.scheduler, args.resume)
    except SweepError as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return 2
    paths = write_tables(rows, spec, out)
    if not args.no_plots and rows:
        from arm_control.sweep_plots import plot_sweep

        drawn = spec  # a tuning run's values are not on the grid: no heat map
        if args.optimize:
            drawn = replace(spec, grid={}, ranges={**spec.ranges, **dict.fromkeys(spec.grid, {})})
        paths += plot_sweep(rows, drawn, out, minimize, constraint)
    text = summary(rows, spec, minimize, constraint, complete, tuned=bool(args.optimize))
    if minimize and (best := best_run(rows, minimize, constraint)) is not None:
        import yaml

        (out / "best.yaml").write_text(
            f"# the best run of {spec.path.name} ({minimize}): bringup {spec.scenario.name} "
            f"--params this file\n" + yaml.safe_dump(best_params(best), sort_keys=False)
        )
        paths.append(out / "best.yaml")
    (out / "summary.txt").write_text(text + "\n")
    print(text)
    print("results: " + "\n         ".join(str(p) for p in [out / "runs.jsonl", *paths]))
    return 0 if complete else 130


if __name__ == "__main__":
    raise SystemExit(main())
