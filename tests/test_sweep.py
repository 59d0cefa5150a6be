"""Sweeps: a file checked as a whole before anything runs, the runs on a Dask
LocalCluster equal to the same runs in series bit for bit, a failed run kept with its
reason, Ctrl-C keeping what finished and --resume running only the rest, and the best
run's params file reproducing its row."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml

from arm_control import sweep as sweep_cli
from arm_control import sweep_runs
from arm_control.offline import run_scenario
from arm_control.sweep_spec import SweepError, apply_values, check_runs, expand, load_sweep
from arm_sim.scenario import load_scenario

FIXTURES = Path(__file__).resolve().parent / "fixtures"
ROOT = Path(__file__).resolve().parents[1]


def _sweep(tmp_path, body: dict) -> Path:
    path = tmp_path / "sweep.yaml"
    doc = {"sweep": {"scenario": str(FIXTURES / "q2_joint_space.yaml"), **body}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))  # the grid in its order
    return path


GAINS = {
    "duration": 0.4,
    "grid": {
        "controller.tasks.joint.kp": [100.0, 400.0],
        "controller.tasks.joint.kd": [20.0, 40.0],
    },
    "objective": {"minimize": "joint_rms_deg", "constraint": "peak_torque_Nm <= 500"},
}


def _metrics(rows) -> str:
    """The rows without their wall time, as exact text (repr of every float; NaN equal)."""
    return json.dumps([{k: v for k, v in r.items() if k != "wall_s"} for r in rows], sort_keys=True)


def test_a_bad_sweep_is_refused_with_every_problem(tmp_path):
    path = _sweep(tmp_path, {
        "grid": {"controller.tasks.joint.kpp": [1.0], "controller.tasks.joint.kd": [-1.0, 5.0]},
        "random": {"samples": 0, "ranges": {"trajectory.times": {"low": 1.0}}},
        "metricz": [],
    })  # fmt: skip
    with pytest.raises(SweepError) as exc:
        load_sweep(path)
    text = str(exc.value)
    assert "unknown key 'metricz'; did you mean 'metrics'?" in text
    assert "sweep.random.samples: a whole number >= 1" in text
    assert "sweep.random.ranges.trajectory.times: {low: L, high: H}" in text
    good = _sweep(
        tmp_path,
        {"grid": {"controller.tasks.joint.kpp": [1.0], "controller.tasks.joint.kd": [-1.0, 5.0]}},
    )
    spec = load_sweep(good)
    with pytest.raises(SweepError) as exc:
        check_runs(spec, expand(spec))
    text = str(exc.value)
    assert "refused before any run" in text
    assert "tasks.joint.kpp" in text and "did you mean 'tasks.joint.kp'" in text
    assert "tasks.joint.kd" in text and ">=" in text  # the negative gain, with its range
    assert "(2 runs, the first 0)" in text  # the unknown name is in both runs: said once


def test_random_samples_are_drawn_from_the_seed_and_shared_by_the_grid(tmp_path):
    spec = load_sweep(_sweep(tmp_path, {
        "grid": {"controller.tasks.joint.kp": [100.0, 400.0]},
        "random": {"samples": 3, "seed": 7, "ranges": {"controller.arm.link_masses": {"factor": [0.9, 1.1]}}},
    }))  # fmt: skip
    runs = expand(spec)
    assert [r.index for r in runs] == list(range(6))
    masses = [tuple(r.values["controller.arm.link_masses"]) for r in runs]
    assert masses[:3] == masses[3:] and len(set(masses)) == 3  # each grid point, the same draws
    assert all(0.9 <= m <= 1.1 for ms in masses for m in ms)  # the base masses are 1 kg
    assert expand(load_sweep(spec.path)) == runs  # the same seed, the same runs


def test_a_local_cluster_gives_the_rows_of_the_runs_in_series(tmp_path):
    spec = load_sweep(_sweep(tmp_path, GAINS))
    series, done = sweep_cli.run_sweep(spec, tmp_path / "series", workers=0)
    assert done and len(series) == 4 and not any(r["error"] for r in series)
    dask, done = sweep_cli.run_sweep(spec, tmp_path / "dask", workers=2)
    assert done
    assert _metrics(dask) == _metrics(series)  # bit for bit, in run order
    # and each is the offline loop called directly
    base = spec.base()
    run = expand(spec, base)[3]
    direct = sweep_runs.metric_columns(run_scenario(apply_values(base, run.values), duration=0.4))
    assert json.dumps({k: series[3][k] for k in direct}) == json.dumps(direct)


def test_a_failed_run_is_kept_with_its_reason_and_the_sweep_goes_on(tmp_path, monkeypatch):
    real = sweep_runs.run_scenario

    def flaky(scen, duration=None):
        if scen.sections["controller"]["tasks.joint.kp"] == 400.0:
            raise FloatingPointError("the state left the reals")
        return real(scen, duration=duration)

    monkeypatch.setattr(sweep_runs, "run_scenario", flaky)
    spec = load_sweep(_sweep(tmp_path, GAINS))
    rows, done = sweep_cli.run_sweep(spec, tmp_path / "out", workers=0)
    assert done and [bool(r["error"]) for r in rows] == [False, False, True, True]
    assert rows[2]["error"] == "FloatingPointError: the state left the reals"
    best = sweep_cli.best_run(rows, "joint_rms_deg", None)
    assert best["run"] in (0, 1)  # failed runs are never the best


def test_ctrl_c_keeps_the_finished_runs_and_resume_runs_only_the_rest(tmp_path, monkeypatch):
    spec = load_sweep(_sweep(tmp_path, GAINS))
    out = tmp_path / "out"
    calls = []
    real = sweep_cli.run_one

    def interrupted(index, scen, duration):
        if index == 2:
            raise KeyboardInterrupt
        calls.append(index)
        return real(index, scen, duration)

    monkeypatch.setattr(sweep_cli, "run_one", interrupted)
    rows, done = sweep_cli.run_sweep(spec, out, workers=0)
    assert not done and [r["run"] for r in rows] == [0, 1]
    with (out / "runs.jsonl").open("a") as f:
        f.write('{"key": "2:controller.tasks')  # a line a kill cut short
    calls.clear()
    monkeypatch.setattr(sweep_cli, "run_one", real)
    counting = []
    monkeypatch.setattr(sweep_cli, "run_one", lambda i, s, d: counting.append(i) or real(i, s, d))
    rows, done = sweep_cli.run_sweep(spec, out, workers=0, resume=True)
    assert done and counting == [2, 3] and [r["run"] for r in rows] == [0, 1, 2, 3]
    fresh, _ = sweep_cli.run_sweep(spec, tmp_path / "fresh", workers=0)
    assert _metrics(rows) == _metrics(fresh)


def test_the_command_writes_the_tables_plots_and_a_best_params_file_that_reproduces_its_row(
    tmp_path, capsys
):
    import pyarrow.parquet as pq

    path = _sweep(tmp_path, GAINS)
    out = tmp_path / "out"
    assert sweep_cli.main([str(path), "--workers", "0", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "4 runs of q2_joint_space.yaml, 0 failed" in text and "best joint_rms_deg" in text
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    table = pq.read_table(out / "runs.parquet").to_pylist()
    assert [t["run"] for t in table] == [0, 1, 2, 3]
    assert [t["joint_rms_deg"] for t in table] == [
        r["joint_rms_deg"] for r in sorted(rows, key=lambda r: r["run"])
    ]
    header = (out / "runs.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["run", "error", "controller.tasks.joint.kp", "controller.tasks.joint.kd"]
    assert {"metrics.png", "heatmap.png"} <= {p.name for p in out.iterdir()}
    best = yaml.safe_load((out / "best.yaml").read_text())
    row = min(rows, key=lambda r: r["joint_rms_deg"])
    assert best == {"controller": {"ros__parameters": {"tasks": {"joint": {
        "kp": row["values"]["controller.tasks.joint.kp"], "kd": row["values"]["controller.tasks.joint.kd"]}}}}}  # fmt: skip
    again = sweep_runs.metric_columns(
        run_scenario(
            load_scenario(FIXTURES / "q2_joint_space.yaml", out / "best.yaml"), duration=0.4
        )
    )
    assert all(again[k] == row[k] or (math.isnan(again[k]) and math.isnan(row[k])) for k in again)


def test_the_shipped_sweeps_are_valid():
    paths = sorted((ROOT / "config" / "sweeps").glob("*.yaml"))
    assert paths
    for path in paths:
        spec = load_sweep(path)
        check_runs(spec, expand(spec))
