"""make bench, section sweep: a sweep's throughput against its workers.

The offline loop of Q2 (1 s of sim time a run) called directly, then through the sweep's
row (``run_one``: the loop and the metrics), then on a Dask ``LocalCluster`` of one and of
two worker processes, as ``arm_control.sweep`` submits them (the cluster started and
warmed before the clock runs).  Goal: two workers at least 1.8x one; the overhead of a
run on a worker against calling the loop directly is printed beside.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "config" / "scenarios" / "q2_joint_space.yaml"
DURATION = 1.0  # sim s a run
RUNS = 48  # runs a measurement on the cluster (the direct calls: the first 16)


def _gains(k: int) -> dict[str, float]:
    """The k-th run's gains: a spread of kp and kd, so no two runs are one."""
    return {
        "controller.tasks.joint.kp": 100.0 + 25.0 * k,
        "controller.tasks.joint.kd": 20.0 + 1.0 * k,
    }


def _on_cluster(workers: int, scenarios) -> float:
    """Runs per second on a LocalCluster of ``workers`` processes (start-up excluded)."""
    from distributed import Client, LocalCluster, wait

    from arm_control.sweep_runs import run_one

    with LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as cluster, Client(cluster) as client:  # fmt: skip
        wait([client.submit(run_one, -1 - i, scenarios[0], DURATION, pure=False)
              for i in range(workers)])  # fmt: skip
        t0 = time.perf_counter()
        futures = [
            client.submit(run_one, k, s, DURATION, pure=False) for k, s in enumerate(scenarios)
        ]
        rows = client.gather(futures)
        took = time.perf_counter() - t0
    assert all(not r["error"] for r in rows), [r["error"] for r in rows if r["error"]]
    return len(scenarios) / took


def bench_sweep(row) -> None:
    from arm_control.offline import run_scenario
    from arm_control.sweep_runs import run_one
    from arm_control.sweep_spec import apply_values
    from arm_sim.scenario import load_scenario

    base = load_scenario(SCENARIO)
    scenarios = [apply_values(base, _gains(k)) for k in range(RUNS)]
    run_scenario(scenarios[0], duration=DURATION)  # the compiled kernels, warm

    def per_run(fn) -> float:  # [s] the better of two passes over every run
        best = float("inf")
        for _ in range(2):
            t0 = time.perf_counter()
            for k, s in enumerate(scenarios[:16]):
                fn(k, s)
            best = min(best, (time.perf_counter() - t0) / 16)
        return best

    direct = per_run(lambda k, s: run_scenario(s, duration=DURATION))
    row_s = per_run(lambda k, s: run_one(k, s, DURATION))
    one = _on_cluster(1, scenarios)
    two = _on_cluster(2, scenarios)
    row("sweep: Q2 run (1 s sim) called directly", direct * 1e3, "ms/run")
    row("sweep: the same run as a sweep's row (+ metrics)", row_s * 1e3, "ms/run")
    row("sweep: on a LocalCluster, 1 worker", one, "runs/s")
    over = 100.0 * (1.0 / one / direct - 1.0)
    row("sweep: a run on 1 worker against calling it directly", over, "% longer")
    row("sweep: on a LocalCluster, 2 workers", two, "runs/s")
    ratio = two / one
    row("sweep: 2 workers against 1", ratio, "x", ">= 1.8", ratio >= 1.8)
