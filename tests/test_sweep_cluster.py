"""A sweep on a Dask cluster across hosts (network namespaces, tests/multihost.py): the
scheduler on one host, a worker on each of the two others, the sweep's client beside
the scheduler (``--scheduler tcp://HOST:PORT``, as docs/sweeps.md shows it): the same
rows, bit for bit, as the same runs in series in this process.  Skips with the reason
where namespaces cannot be made."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import yaml

from arm_control import sweep as sweep_cli
from arm_control.sweep_spec import load_sweep

from multihost import ADDRESS, VENV_BIN, Hosts, available

pytestmark = [pytest.mark.multihost]

WHY = available()
if WHY is not None:
    pytest.skip(f"the cluster test needs network namespaces: {WHY}", allow_module_level=True)

FIXTURES = Path(__file__).resolve().parent / "fixtures"
GAINS = {
    "scenario": str(FIXTURES / "q2_joint_space.yaml"),
    "duration": 0.4,
    "grid": {
        "controller.tasks.joint.kp": [100.0, 400.0, 1600.0],
        "controller.tasks.joint.kd": [20.0, 40.0],
    },
}


def _rows(path: Path) -> str:
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    rows.sort(key=lambda r: r["run"])
    return json.dumps([{k: v for k, v in r.items() if k != "wall_s"} for r in rows])


def test_a_sweep_on_a_cluster_across_hosts_equals_the_runs_in_series(tmp_path):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"sweep": GAINS}, sort_keys=False))
    port = 20000 + os.getpid() % 20000
    address = f"tcp://{ADDRESS['b']}:{port}"
    dask = str(Path(VENV_BIN) / "dask")
    out = tmp_path / "cluster"
    with Hosts(tmp_path) as hosts:
        scheduler = hosts.run(
            "b", "scheduler", dask, "scheduler", "--host", ADDRESS["b"], "--port", str(port),
            "--no-dashboard",
        )  # fmt: skip
        assert scheduler.wait_for("Scheduler at", 60.0), scheduler.text()[-2000:]
        workers = [
            hosts.run(
                h, f"worker_{h}", dask, "worker", address, "--nworkers", "1", "--nthreads", "1",
                "--no-dashboard", "--name", f"worker-{h}", "--host", ADDRESS[h],
            )
            for h in ("a", "c")
        ]  # fmt: skip
        for w in workers:
            assert w.wait_for("Registered to", 90.0), w.text()[-2000:]
        client = hosts.run(
            "b", "sweep", str(Path(VENV_BIN) / "python"), "-m", "arm_control.sweep", str(sweep),
            "--scheduler", address, "--out", str(out), "--no-plots",
        )  # fmt: skip
        client.p.wait(timeout=600)
        text = client.text()
        assert client.p.returncode == 0, text[-3000:]
        log = scheduler.text()
        for h in ("a", "c"):  # both hosts' workers joined the cluster
            assert f"Register worker addr: tcp://{ADDRESS[h]}:" in log, log[-3000:]
    assert "6 runs of q2_joint_space.yaml, 0 failed" in text, text
    series, done = sweep_cli.run_sweep(load_sweep(sweep), tmp_path / "series", workers=0)
    assert done and _rows(out / "runs.jsonl") == _rows(tmp_path / "series" / "runs.jsonl")
