"""One real-time policy (arm_msgs_py.realtime), whatever says ``mode: realtime``: the flag,
the scenario, a params file, or ``ros2 run ... -p mode:=realtime``."""

from __future__ import annotations

import sys
import time

import pytest

from arm_bringup.cli import parse_args, with_placement
from arm_bringup.plan import Run
from arm_msgs_py.realtime import (
    PRIORITY_BELOW,
    ProcessPolicy,
    configure_process,
    effective_mode,
    effective_parameters,
    fifo_priority,
    priority,
    thread_names,
)
from arm_sim.simulator_node import process_policy

from rosgraph import FIXTURES, Proc, stop_all

Q4 = FIXTURES / "q4_task_hierarchy.yaml"


def _plan(tmp_path, *argv):
    run = Run(parse_args([str(Q4), *argv]))
    try:
        import yaml

        overrides = yaml.safe_load(run.override_file.read_text())
        controller = overrides["controller"]["ros__parameters"]
        # every run has an identity of its own, the same for all of its nodes
        assert controller.pop("graph_id") == run.graph_id
        assert overrides["simulator"]["ros__parameters"]["graph_id"] == run.graph_id
        return run.policy, run.trajectory_priority, controller
    finally:
        run.tmp.cleanup()


@pytest.mark.parametrize("local", [["--separate"], [], ["--in-process"]])
def test_a_params_file_that_says_realtime_gets_the_set_up_of_the_flag(tmp_path, local):
    extra = tmp_path / "rt.yaml"
    extra.write_text("simulator:\n  ros__parameters:\n    mode: realtime\n")
    by_flag = _plan(tmp_path, "--realtime", *local)
    by_file = _plan(tmp_path, "--params", str(extra), *local)
    lockstep = _plan(tmp_path, *local)
    assert by_flag == by_file
    assert by_flag[1] == priority("trajectory", 50) > 0
    assert by_flag[2]["realtime_priority"] == priority("controller", 50)
    assert by_flag[0].realtime == (local != ["--separate"])  # a loop only with nodes here
    assert by_flag[0].asynchronous_publication == (local == [])  # composed: the default
    assert lockstep[0] == ProcessPolicy(False) and lockstep[1] == 0
    assert "realtime_priority" not in lockstep[2]


def test_the_simulator_process_follows_its_effective_mode(tmp_path):
    extra = tmp_path / "rt.yaml"
    extra.write_text("/**:\n  ros__parameters:\n    mode: realtime\n")
    by_p = process_policy(["sim", "--ros-args", "-p", "mode:=realtime"])
    by_file = process_policy(["sim", "--ros-args", "--params-file", str(extra)])
    assert by_p == by_file == ProcessPolicy.for_process(True, 50)
    assert by_p.realtime
    assert not process_policy(["sim", "--ros-args", "--params-file", str(Q4)]).realtime
    # a later -p wins over a file, as rcl does
    args = ["sim", "--ros-args", "--params-file", str(extra), "-p", "mode:=lockstep"]
    assert effective_mode(args) == "lockstep"
    assert effective_parameters(args, "simulator")["mode"] == "lockstep"


def test_configure_process_sets_the_switch_interval_and_the_publication_mode():
    before = sys.getswitchinterval()
    env: dict = {}
    try:
        assert configure_process(ProcessPolicy(False), env) == [] and env == {}
        assert sys.getswitchinterval() == before
        configure_process(ProcessPolicy(True, 0, asynchronous_publication=True), env)
        assert sys.getswitchinterval() <= 2.5e-4
        assert env == {"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"}
    finally:
        sys.setswitchinterval(before)


def test_the_priority_table_orders_the_threads_below_the_stepping_thread():
    base = 50
    assert priority("stepping", base) == base
    assert all(priority(role, base) < base for role in PRIORITY_BELOW if role != "stepping")
    assert priority("publishing", base) > priority("executor", base) > priority("trajectory", base)
    assert all(priority(role, 0) == 0 for role in PRIORITY_BELOW)
    with pytest.raises(KeyError, match="stepping"):
        priority("stepper", base)


_PROMOTE = r"""
import json, os, threading
from arm_msgs_py.realtime import DdsThreads, fifo_priority, set_fifo

def named(name, ready, stop):
    with open(f"/proc/self/task/{threading.get_native_id()}/comm", "w") as fh:
        fh.write(name)
    ready.append(threading.get_native_id())
    stop.wait(30)

stop, ids = threading.Event(), {}
for name in ("dds.shm.7411", "dds.asyn.0.1", "dds.ev.0", "other"):
    ready = []
    threading.Thread(target=named, args=(name, ready, stop), daemon=True).start()
    while not ready:
        pass
    ids[name] = ready[0]
error = set_fifo(10)  # the executor thread; the threads above were made before, at normal
threads = DdsThreads()
promoted = threads.poll(0.0)
again = threads.poll(0.5)  # within its period: nothing looked at
print(json.dumps({"error": error, "promoted": promoted, "again": again,
                  **{name: fifo_priority(tid) for name, tid in ids.items()}}))
stop.set()
"""


def test_fast_dds_threads_get_the_executor_threads_priority():
    """Threads made by a SCHED_FIFO thread with SCHED_RESET_ON_FORK run at normal priority:
    DdsThreads gives the process's DDS receive threads the calling thread's priority, once
    each, and leaves every other thread alone, the DDS sender and event threads too (in a
    process of its own: SCHED_FIFO is set)."""
    import json
    import subprocess

    out = subprocess.run(
        [sys.executable, "-c", _PROMOTE], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    if got["error"] is None:  # allowed to use SCHED_FIFO (root, CAP_SYS_NICE, rtprio)
        assert got["promoted"] == ["dds.shm.7411"] and got["dds.shm.7411"] == 10, got
    else:  # not allowed: the caller is no FIFO thread, so nothing is promoted
        assert got["promoted"] == [] and got["dds.shm.7411"] == 0, got
    assert got["again"] == [], got
    assert got["dds.asyn.0.1"] == got["dds.ev.0"] == got["other"] == 0, got


def test_bringup_runs_composed_unless_told_and_takes_one_placement():
    assert parse_args([str(Q4)]).placement == "composed"
    assert parse_args([str(Q4), "--separate"]).placement == "separate"
    assert parse_args([str(Q4), "--in-process"]).placement == "in-process"
    with pytest.raises(SystemExit):  # argparse: "not allowed with argument"
        parse_args([str(Q4), "--separate", "--composed"])
    # scripts that measure one placement say it, whatever the default
    assert with_placement(["--record", "b"]) == ["--separate", "--record", "b"]
    assert with_placement(["--composed", "--realtime"]) == ["--composed", "--realtime"]
    assert parse_args([str(Q4), *with_placement([])]).placement == "separate"
    with pytest.raises(ValueError, match="placement '--elsewhere'"):
        with_placement([], "--elsewhere")


@pytest.mark.ros
def test_only_the_composed_process_promotes_its_dds_threads(tmp_path):
    """The loop's two ends as processes of their own (``ros2 run``, --separate): each
    executor runs under SCHED_FIFO, but their Fast DDS threads stay at normal priority (with
    the receive threads promoted there the recorder fell behind and every writer repaired
    it: docs/realtime.md).  Read from /proc: each thread's scheduling policy."""
    rt = ["--ros-args", "--params-file", str(Q4), "-p", "mode:=realtime"]
    sim = Proc("ros2", "run", "arm_sim", "simulator", *rt, log=tmp_path / "sim.log")
    ctl = Proc(
        "ros2", "run", "arm_control", "controller", "--ros-args", "--params-file", str(Q4),
        "-p", "realtime_priority:=49", log=tmp_path / "ctl.log",
    )  # fmt: skip
    try:
        assert sim.wait_for("waiting for", 60), sim.text()[-2000:]
        time.sleep(2.0)  # past DdsThreads.PERIOD_S, were it polled
        for p in (sim, ctl):
            assert p.p.poll() is None, p.text()[-2000:]
            threads = thread_names(f"/proc/{p.p.pid}/task").items()
            got = {f"{n}/{t}": fifo_priority(t) for t, n in threads if n.startswith("dds.")}
            assert got and not any(got.values()), got
            assert "Fast DDS threads under SCHED_FIFO" not in p.text()
    finally:
        stop_all(sim, ctl)
