"""Tuning (sweep --optimize): the search space read off a sweep file, Optuna's trials on
the seed's Q2 beating the shipped gains under the constraint, the same trials again from
the same seed, every row on Dask workers the row of its values, and the best params file
reproducing its row."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml

from arm_control import sweep as sweep_cli
from arm_control import tune
from arm_control.offline import run_scenario
from arm_control.sweep_runs import metric_columns, run_one
from arm_control.sweep_spec import Constraint, SweepError, apply_values, load_sweep
from arm_sim.scenario import load_scenario

FIXTURES = Path(__file__).resolve().parent / "fixtures"
Q2 = FIXTURES / "q2_joint_space.yaml"
GAINS = {
    "duration": 1.0,
    "grid": {
        "controller.tasks.joint.kp": [25.0, 100.0, 400.0, 1600.0],
        "controller.tasks.joint.kd": [10.0, 20.0, 40.0, 80.0],
    },
}


def _sweep(tmp_path, body: dict) -> Path:
    path = tmp_path / "sweep.yaml"
    doc = {"sweep": {"scenario": str(Q2), **body}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _gains(tmp_path) -> Path:
    return _sweep(tmp_path, GAINS)


def test_the_search_space_is_the_sweep_files_and_a_grid_of_words_is_refused(tmp_path):
    spec = load_sweep(
        _sweep(tmp_path, {
            "grid": {
                "controller.tasks.joint.kp": [25.0, 1600.0],  # a decade or more: log
                "trajectory.times": [[0.0, 2.0], [0.0, 3.0]],  # only the second element moves
            },
            "random": {"samples": 2, "seed": 1, "ranges": {
                "controller.arm.link_masses": {"factor": [0.9, 1.1]},
                "controller.tasks.joint.kd": {"low": 10.0, "high": 40.0},
            }},
        })
    )  # fmt: skip
    base = spec.base()
    dims, template = tune.search_space(spec, base)
    by = {d.name: d for d in dims}
    assert by["controller.tasks.joint.kp"].log and not by["controller.tasks.joint.kd"].log
    assert "trajectory.times[0]" not in by and by["trajectory.times[1]"].low == 2.0
    masses = base.params("controller")["arm.link_masses"]
    assert [d.name for d in dims if d.factor] == [
        f"controller.arm.link_masses[{i}]" for i in range(len(masses))
    ]
    chosen = {d.name: d.high for d in dims}
    values = tune.values_of(dims, template, chosen)
    assert values["trajectory.times"] == [0.0, 3.0]
    assert values["controller.arm.link_masses"] == pytest.approx([1.1 * m for m in masses])
    assert values["controller.tasks.joint.kp"] == 1600.0
    words = load_sweep(_sweep(tmp_path, {"grid": {"controller.task_stack": [["joint"]]}}))
    with pytest.raises(SweepError, match="the tuner searches numbers"):
        tune.search_space(words, words.base())


def test_a_constraint_is_met_at_or_below_zero():
    at_most = Constraint.parse("peak_torque_Nm <= 150")
    assert tune.violation(at_most, {"peak_torque_Nm": 140.0}) == -10.0
    assert tune.violation(at_most, {"peak_torque_Nm": 150.0}) == 0.0
    assert tune.violation(Constraint.parse("clearance_min_m > 0.1"), {"clearance_min_m": 0.1}) > 0
    assert tune.violation(at_most, {"error": "diverged"}) > 0  # no column: missed
    assert tune.violation(None, {}) == 0.0


def test_tuning_q2_beats_the_shipped_gains_under_the_constraint_and_is_repeatable(tmp_path, capsys):
    path = _gains(tmp_path)
    out = tmp_path / "out"
    args = [str(path), "--optimize", "joint_rms_deg", "--constraint", "peak_torque_Nm <= 150"]
    args += ["--trials", "12", "--seed", "5", "--workers", "0", "--no-plots"]
    assert sweep_cli.main([*args, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "run 0 as shipped and 12 trials of q2_joint_space.yaml, 0 failed" in text, text
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert [r["run"] for r in rows] == list(range(13))
    shipped, trials = rows[0], rows[1:]
    assert shipped["values"] == {
        "controller.tasks.joint.kp": 400.0,
        "controller.tasks.joint.kd": 40.0,
    }  # the scenario's own
    ok = Constraint.parse("peak_torque_Nm <= 150")
    best = min((r for r in trials if ok.met(r)), key=lambda r: r["joint_rms_deg"])
    assert best["joint_rms_deg"] < shipped["joint_rms_deg"] and ok.met(best), (best, shipped)
    assert "as shipped (run 0): joint_rms_deg" in text and "% less" in text
    for r in trials:
        kp, kd = r["values"]["controller.tasks.joint.kp"], r["values"]["controller.tasks.joint.kd"]
        assert 25.0 <= kp <= 1600.0 and 10.0 <= kd <= 80.0
    # the best params file is that row's
    params = yaml.safe_load((out / "best.yaml").read_text())
    assert params["controller"]["ros__parameters"]["tasks"]["joint"] == {
        "kp": best["values"]["controller.tasks.joint.kp"],
        "kd": best["values"]["controller.tasks.joint.kd"],
    }
    again = metric_columns(run_scenario(load_scenario(Q2, out / "best.yaml"), duration=1.0))
    assert again["joint_rms_deg"] == best["joint_rms_deg"]
    # the same seed in series: the same trials, the same rows
    assert sweep_cli.main([*args, "--out", str(tmp_path / "again")]) == 0
    rows2 = [json.loads(x) for x in (tmp_path / "again" / "runs.jsonl").read_text().splitlines()]
    assert [r["values"] for r in rows2] == [r["values"] for r in rows]


def test_tuning_on_two_dask_workers_gives_each_trial_the_row_of_its_values(tmp_path):
    spec = load_sweep(_gains(tmp_path))
    rows, done = sweep_cli.run_tuning(
        spec, tmp_path / "out", "joint_rms_deg", None, trials=4, workers=2, seed=2
    )
    assert done and [r["run"] for r in rows] == [0, 1, 2, 3, 4]
    base = spec.base()
    for r in rows[1:]:
        alone = run_one(r["run"], apply_values(base, r["values"]), 1.0)
        for k, v in alone.items():
            if k != "wall_s":
                assert r[k] == v or (math.isnan(v) and math.isnan(r[k])), (k, r[k], v)
