"""Running the plan: the processes started, the nodes of this process spun, the stop.

The nodes of the graph go first at the stop (those of this process among them: their
last messages acknowledged by the recorder before it goes), then the recorder: SIGINT,
then SIGTERM, then SIGKILL, each after a grace period.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from arm_bringup.compose import composed_nodes, in_process_nodes
from arm_bringup.summary import summary
from arm_bringup.watcher import Watcher
from arm_msgs_py.realtime import configure_process, set_fifo
from arm_msgs_py.spin import SUPERVISOR_ENV

__all__ = ["run_graph", "signal_out"]

GRACE_S = 5.0
# how often the supervising loop looks after the graph (the children alive, the stop, the
# watcher's requests, new DDS threads) [s]: between, it only spins.  In the composed process
# the executor takes a callback a millisecond (the setpoints), and looking after the graph
# on each of them (three waitpid calls among it) was work under the interpreter lock that
# the stepping thread waited for
HOUSEKEEPING_S = 0.02


def signal_out(procs: dict[str, subprocess.Popen]) -> dict[str, str]:
    """SIGINT, then SIGTERM, then SIGKILL, each after a grace period; the processes that
    needed more than SIGINT, each with why (for the summary)."""
    escalated: dict[str, str] = {}
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = {n: p for n, p in procs.items() if p.poll() is None}
        if not alive:
            return escalated
        for name, p in alive.items():
            if sig != signal.SIGINT:
                escalated[name] = (
                    f"{signal.Signals(sig).name}: still running {GRACE_S:g} s after "
                    + ("SIGINT" if sig == signal.SIGTERM else "SIGINT and SIGTERM")
                )
            p.send_signal(sig)
        deadline = time.monotonic() + GRACE_S
        for p in alive.values():
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
    return escalated


def _start(run, env, out) -> dict[str, subprocess.Popen]:
    procs = {}
    for name in run.nodes:
        if name in run.local:
            continue
        cmd = [*run.commands[name], *run.ros_args]
        procs[name] = subprocess.Popen(
            cmd, env=env, stdout=out, stderr=None, start_new_session=True
        )
        if name == "trajectory":  # it feeds every tick's setpoint (real time: SCHED_FIFO)
            error = set_fifo(run.trajectory_priority, procs[name].pid)
            if error is not None:
                print(f"bringup: trajectory: {error}", file=sys.stderr)
    return procs


def run_graph(run) -> int:
    """Run ``run`` (an :class:`arm_bringup.plan.Run`) to its end; the exit status."""
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.signals import SignalHandlerOptions

    from arm_msgs_py.spin import (
        CallbackGuard,
        DdsFollower,
        StopFlag,
        apply_executor_priority,
        stop_nodes,
    )

    env = dict(os.environ)  # the processes it starts: their own set-up, from their mains
    env[SUPERVISOR_ENV] = str(os.getpid())  # they stop when bringup dies, however it dies
    out = subprocess.DEVNULL if run.args.quiet else None
    for problem in configure_process(run.policy):
        print(f"bringup: {problem}", file=sys.stderr)
    flag = StopFlag()
    quiet = ["--log-level", "error"] if run.args.quiet else []
    rclpy.init(
        args=run.ros_args if run.local else ["--ros-args", *run.namespace_args, *quiet],
        signal_handler_options=SignalHandlerOptions.NO,
    )
    local = []
    try:
        if run.args.placement == "in-process":
            local = in_process_nodes(run.nodes)
        elif run.local:
            local = composed_nodes()
    except (ValueError, ParameterException) as exc:
        print(f"bringup: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    watcher = Watcher(rclpy.create_node("bringup"), run.changes, run.hold, run.graph_id)
    for node in local:  # one executor for this process: the watcher's
        watcher.executor.add_node(node)
    # the executor thread takes the interpreter lock the stepping thread needs: in real time
    # no other process may preempt it while it holds it (docs/realtime.md)
    apply_executor_priority(local)
    guard = CallbackGuard(watcher.node.get_logger())
    dds = DdsFollower(watcher.node.get_logger())
    t0 = time.monotonic()
    procs: dict[str, subprocess.Popen] = {}
    escalated: dict[str, str] = {}
    failed = []
    reached = False
    local_status = 0
    try:
        procs = _start(run, env, out)
        deadline = t0 + run.args.timeout
        due = 0.0  # the next housekeeping
        while (now := time.monotonic()) < deadline:
            if flag.stop or not rclpy.ok():
                print("bringup: interrupted", file=sys.stderr)
                break
            guard.spin_once(watcher.executor, 0.05)
            if now < due:
                continue
            due = now + HOUSEKEEPING_S
            dds.poll()
            watcher.poll()
            if watcher.stopped:
                reached = watcher.sim_time >= run.duration - 1e-9
                break
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead:
                failed += dead
                print(f"bringup: node(s) {dead} exited early", file=sys.stderr)
                break
        else:
            print(
                f"bringup: timed out after {run.args.timeout:g} s wall at sim time "
                f"{watcher.sim_time:.3f} s",
                file=sys.stderr,
            )
    except KeyboardInterrupt:
        print("bringup: interrupted", file=sys.stderr)
    finally:
        escalated = signal_out({k: p for k, p in procs.items() if k != "recorder"})
        if local:
            local_status = stop_nodes(watcher.executor, local)
        escalated.update(signal_out({k: p for k, p in procs.items() if k == "recorder"}))
        wall = time.monotonic() - t0  # shutdown and the bag's finishing included
        watcher.close()
        rclpy.try_shutdown()
    statuses = {n: p.returncode for n, p in procs.items()}
    statuses.update({n: local_status for n in run.local})
    summary(run, watcher, wall, statuses, reached, escalated)
    bad = [n for n, c in statuses.items() if c not in (0, -signal.SIGINT)]
    return 0 if reached and not bad and not failed else 1
