"""bringup: run a scenario as a ROS 2 graph, to a duration in sim time, then stop cleanly.

    ros2 run arm_sim bringup config/scenarios/q5_obstacle_avoidance.yaml \\
        [--duration S] [--params EXTRA.yaml ...] [--record DIR] [--in-process | --composed]
        [--realtime] [--foxglove [PORT]]

Starts the controller, trajectory, (recorder) and simulator nodes as separate
processes with the scenario file (and the extra files, later ones override),
or all in this process on one executor with ``--in-process`` (as ROS 2
composition does: same topics, same results).  ``--composed`` runs the simulator
and the controller in this process with the controller's loop inside the
simulator's, as ros2_control's controller manager runs ``update()``
(:mod:`arm_control.composed`): the command path never leaves the loop; the
trajectory, the recorder and the bridge stay processes of their own.  It watches /clock, and when sim
time reaches the duration (default: the scenario's ``bringup.duration``) it
stops every node it started: SIGINT, then SIGTERM, then SIGKILL, each after a
grace period.  It exits non-zero if a node failed, and prints a summary.

Before anything starts, the whole scenario is validated against the parameter
tables of the nodes it runs (:func:`arm_sim.scenario.check_scenario`); the nodes
are found through the declared registry (:mod:`arm_sim.registry`, entry points),
and a node that is not registered is an error, never skipped.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from arm_msgs_py import diagnostics as diag
from arm_msgs_py.paramspec import ParamError
from arm_sim.registry import node_class, node_package
from arm_sim.scenario import check_scenario, load_scenario

__all__ = ["main"]

GRACE_S = 5.0
PUBLICATION_MODE = (
    "RMW_FASTRTPS_PUBLICATION_MODE"  # rmw_fastrtps: SYNCHRONOUS (Jazzy) | ASYNCHRONOUS
)


def find_executable(package: str, executable: str) -> list[str]:
    """The command for ``ros2 run package executable``: the ament index lookup of
    ros2run (``<prefix>/lib/<package>/<executable>``)."""
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        marker = Path(prefix, "share", "ament_index", "resource_index", "packages", package)
        path = Path(prefix, "lib", package, executable)
        if marker.is_file() and path.is_file() and os.access(path, os.X_OK):
            return [str(path)]
    raise ParamError(
        f"ros2 run {package} {executable}: not found in the ament index (AMENT_PREFIX_PATH); "
        "is the workspace built and its environment active (source .venv/bin/activate)?"
    )


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="bringup", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="scenario parameter file (config/scenarios/*.yaml); before or after the options",
    )
    parser.add_argument(
        "--duration", type=float, default=None, help="sim time to run [s] (default: the scenario's)"
    )
    parser.add_argument(
        "--params",
        nargs="+",
        default=[],
        metavar="EXTRA.yaml",
        help="parameter files that override the scenario, in order",
    )
    parser.add_argument(
        "--record",
        metavar="DIR",
        default=None,
        help="record the run to DIR (rosbag2: metadata.yaml + .mcap)",
    )
    parser.add_argument(
        "--in-process", action="store_true", help="all nodes in this process on one executor"
    )
    parser.add_argument(
        "--composed",
        action="store_true",
        help="the simulator and the controller in this process, the controller's loop in the "
        "simulator's (read -> update -> write in one tick, as ros2_control); the other nodes "
        "as processes",
    )
    parser.add_argument(
        "--realtime",
        action="store_true",
        help="the simulator steps on the wall clock at its control period (mode realtime) "
        "instead of lockstep",
    )
    parser.add_argument(
        "--foxglove",
        nargs="?",
        type=int,
        const=8765,
        default=None,
        metavar="PORT",
        help="start the Foxglove bridge with the graph (ws://localhost:PORT, default 8765)",
    )
    parser.add_argument(
        "--timeout", type=float, default=600.0, help="wall-time limit of the whole run [s]"
    )
    parser.add_argument("--quiet", action="store_true", help="do not show the nodes' log output")
    args = parser.parse_args(argv)
    if args.composed and args.in_process:
        parser.error(
            "--composed and --in-process: choose one (--composed runs the simulator "
            "and the controller here, --in-process every node)"
        )
    if args.scenario is None:
        # "--params X.yaml scenario.yaml": the scenario is the file after the --params files
        if len(args.params) < 2:
            parser.error("the following arguments are required: scenario")
        args.scenario = args.params.pop()
    return args


class Run:
    """The graph of one bringup: files, node list, processes, the clock watcher."""

    def __init__(self, args) -> None:
        self.args = args
        if args.record and Path(args.record).exists():  # before anything starts
            raise ValueError(
                f"--record: {args.record} already exists (a bag is never overwritten): "
                "choose another directory or remove it"
            )
        files = [Path(args.scenario), *map(Path, args.params)]
        scen = load_scenario(*files)
        bridge = ["foxglove_bridge"] if args.foxglove is not None else []
        self.nodes = (
            bridge
            + ["controller", "trajectory"]
            + (["recorder"] if args.record else [])
            + ["simulator"]
        )
        # the whole scenario, as the nodes will read it: never skipped
        built = check_scenario(scen, required=(*self.nodes, "bringup"))
        self.duration = args.duration if args.duration is not None else scen.duration()
        self.changes = _checked_changes(scen, self.nodes, built["bringup"]["set_parameters"])
        self.dt = built["simulator"].physics.dt
        sim_priority = built["simulator"].params["realtime_priority"]
        # real time: the trajectory process below the simulator's threads (0: normal)
        self.trajectory_priority = max(0, int(sim_priority) - 3) if sim_priority else 0
        self.executor_priority = max(0, int(sim_priority) - 2) if sim_priority else 0
        if not self.duration > 0.0:
            raise ParamError(f"--duration: must be > 0 [s], got {self.duration}")
        # the nodes this process runs itself
        self.local = (
            list(self.nodes)
            if args.in_process
            else ["controller", "simulator"]
            if args.composed
            else []
        )
        self.commands = {
            n: find_executable(node_package(n), n) for n in self.nodes if n not in self.local
        }
        self.tmp = tempfile.TemporaryDirectory(prefix="arm_bringup_")
        overrides = {
            "simulator": {
                "ros__parameters": {
                    # all but itself and the bridge listen to /joint_states (composed, the
                    # controller hears them in the loop), and bringup when it has parameter
                    # changes to make at set times
                    "wait_for_subscribers": len(self.nodes)
                    - 1
                    - len(bridge)
                    - bool(args.composed)
                    + bool(self.changes),
                    "stop_time": float(self.duration),
                    **({"mode": "realtime"} if args.realtime else {}),
                }
            },
            "controller": {
                "ros__parameters": {
                    "require_setpoint": True,
                    # real time, separate processes: the controller's answering thread just
                    # below the simulator's stepping thread (composed: the stepping thread)
                    **(
                        {"realtime_priority": max(0, int(sim_priority) - 1)}
                        if args.realtime and "realtime_priority" not in scen.params("controller")
                        else {}
                    ),
                }
            },
        }
        if bridge:
            overrides["foxglove_bridge"] = {"ros__parameters": {"port": int(args.foxglove)}}
        if args.record:
            overrides["recorder"] = {
                "ros__parameters": {
                    "output": str(Path(args.record).resolve()),
                    "scenario_files": [str(f.resolve()) for f in files],
                }
            }
        self.override_file = Path(self.tmp.name, "bringup_overrides.yaml")
        self.override_file.write_text(yaml.safe_dump(overrides))
        self.ros_args = ["--ros-args"]
        for f in [*files, self.override_file]:
            self.ros_args += ["--params-file", str(f.resolve())]


def _checked_changes(scen, nodes, changes):
    """``bringup.set_parameters`` checked as the node would check it at that time: a node
    of this run, a parameter it declares and may change, a value it accepts with the rest
    of its scenario (ParamError saying which and why)."""
    from arm_msgs_py.paramspec import did_you_mean
    from arm_sim.node_params import ParameterChange
    from arm_sim.registry import node_parameters

    tables = node_parameters()
    out = []
    for c in changes:
        where = f"bringup.set_parameters: '{c.t:g} {c.node} {c.name}'"
        if c.node not in nodes:
            raise ParamError(f"{where}: {c.node!r} is not a node of this run ({nodes})")
        table = tables[c.node]
        spec = {s.name: s for s in table.specs}.get(c.name)
        if spec is None:
            raise ParamError(
                f"{where}: {c.node} has no parameter {c.name!r}{did_you_mean(c.name, table.names)}"
            )
        if spec.read_only:
            raise ParamError(
                f"{where}: {c.name} is read-only (it is fixed at start-up): set it in the "
                "scenario instead"
            )
        value = spec.check(c.value)
        values = {k: v for k, v in scen.params(c.node).items() if k in table.names}
        table.validate({**values, c.name: value}, strict=False)
        out.append(ParameterChange(c.t, c.node, c.name, value))
    return out


def _signal_out(procs: dict[str, subprocess.Popen]) -> None:
    """SIGINT, then SIGTERM, then SIGKILL, each after a grace period."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = [p for p in procs.values() if p.poll() is None]
        if not alive:
            return
        for p in alive:
            p.send_signal(sig)
        deadline = time.monotonic() + GRACE_S
        for p in alive:
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from arm_msgs_py.spin import apply_dds_defaults

    apply_dds_defaults()  # for this process and the nodes it starts
    try:
        run = Run(args)
    except (ValueError, OSError) as exc:
        print(f"bringup: {exc}", file=sys.stderr)
        return 2
    try:
        return _run_in_process(run) if args.in_process else _run_processes(run)
    finally:
        run.tmp.cleanup()


class _Watcher:
    """A small node on its own executor that follows the simulator's /diagnostics
    (1 Hz, and once more when it reaches its stop time), for the stop and the summary:
    it does not wake for every tick as a /clock subscriber would."""

    def __init__(self, node, changes=()) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from arm_msgs_py import names
        from arm_msgs_py.ros_qos import VIEW_QOS
        from arm_msgs_py.spin import make_executor

        self.node = node
        self.sim_time = 0.0
        self.rate = 0.0
        self.stopped = False
        self.faults = 0  # the simulator's command timeouts
        self.setpoint_timeouts = 0  # the controller's setpoint waits that timed out
        self.node.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS, self._on_diagnostics, VIEW_QOS
        )
        self.changes = list(changes)
        if self.changes:
            # sim time from the states' stamps (read raw: only the stamp), only when a change
            # waits for it: the simulator counts this reader among those it waits for before
            # it steps (Run), so no state of the run can pass it by, however busy the machine
            from rclpy.parameter_client import AsyncParameterClient
            from sensor_msgs.msg import JointState

            from arm_msgs_py.ros_qos import CONTROL_QOS

            self.clients = {c.node: AsyncParameterClient(node, c.node) for c in self.changes}
            self._subscribe = lambda: self.node.create_subscription(
                JointState, names.JOINT_STATES, self._on_state, CONTROL_QOS, raw=True
            )
        self.state_sub = None
        self.executor = make_executor("events")
        self.executor.add_node(node)

    def poll(self) -> None:
        """Once every node whose parameters change has its parameter services discovered,
        listen to the states (the simulator waits for this reader before it steps: no
        request is sent before its service can take it)."""
        if self.changes and self.state_sub is None:
            if all(c.services_are_ready() for c in self.clients.values()):
                self.state_sub = self._subscribe()

    def _on_state(self, data: bytes) -> None:
        from rclpy.parameter import Parameter

        from arm_msgs_py.cdr import header_stamp_ns

        try:
            t = header_stamp_ns(data) * 1e-9
        except ValueError:
            return  # not ours to reject: the controller counts malformed states
        while self.changes and t >= self.changes[0].t - 1e-12:
            c = self.changes.pop(0)
            future = self.clients[c.node].set_parameters([Parameter(c.name, value=c.value)])
            sent = time.monotonic()
            future.add_done_callback(lambda f, c=c, t=t, w=sent: self._changed(c, t, w, f))

    def _changed(self, c, t: float, sent: float, future) -> None:
        try:
            results = future.result().results
            ok, reason = results[0].successful, results[0].reason
        except Exception as exc:  # the service failed: say so, the run goes on
            ok, reason = False, str(exc)
        print(
            f"bringup: t = {t:.3f} s: {c.node} {c.name} := {c.value!r}: "
            + (
                f"set (answered in {1e3 * (time.monotonic() - sent):.0f} ms wall)"
                if ok
                else f"REFUSED ({reason})"
            ),
            file=sys.stderr,
        )

    def _on_diagnostics(self, msg) -> None:
        statuses = diag.parse_diagnostics(msg)
        ctrl = statuses.get(diag.status_name("controller"))
        if ctrl is not None:
            self.setpoint_timeouts = int(
                ctrl.number(diag.SETPOINT_WAITS_TIMED_OUT, self.setpoint_timeouts)
            )
        status = statuses.get(diag.status_name(diag.SIMULATOR))
        if status is None:
            return
        self.faults = int(status.number(diag.COMMAND_FAULTS, self.faults))
        self.sim_time = max(self.sim_time, status.number(diag.SIM_TIME, 0.0))
        self.rate = status.number(diag.TICKS_PER_S, self.rate)
        self.stopped = self.stopped or status.message == diag.STOPPED

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()


def _summary(
    run: Run, watcher: _Watcher, wall: float, statuses: dict[str, int | None], reached: bool
) -> None:
    ticks = int(round(watcher.sim_time / run.dt)) if run.dt else 0
    print("bringup summary")
    mode = (
        "in-process"
        if run.args.in_process
        else "composed: the controller in the simulator's loop"
        if run.args.composed
        else "separate processes"
    )
    print(f"  scenario   {run.args.scenario}  ({mode})")
    print(
        f"  sim time   {watcher.sim_time:.3f} s of {run.duration:g} s ({'reached' if reached else 'NOT reached'})"
    )
    print(f"  wall time  {wall:.2f} s in all (start-up and shutdown included), {ticks} ticks")
    print(
        f"  rate       {watcher.rate:.0f} ticks/s once running, {watcher.rate * run.dt:.2f}x real time"
    )
    print(
        f"  waits      {watcher.faults} command timeout(s) (safe torque), "
        f"{watcher.setpoint_timeouts} setpoint wait(s) timed out"
    )
    if run.args.record:
        code = statuses.get("recorder")
        ok = code in (0, -signal.SIGINT) and (Path(run.args.record) / "metadata.yaml").is_file()
        print(
            f"  recorded   {run.args.record}"
            if ok
            else f"  recording  FAILED (recorder exit {code}): {run.args.record} is not a finished bag"
        )
    for name, code in statuses.items():
        print(f"  {name:<11} exit {code}")


def _realtime_process(pid: int, priority: int, name: str) -> None:
    """Give a process of the loop SCHED_FIFO (as a launch file's ``chrt -f`` prefix would):
    in real time the trajectory feeds every tick's setpoint, and a normal process is
    preempted by the recorder for milliseconds at a time.  Its threads, made later,
    inherit it; its children do not."""
    if priority <= 0:
        return
    try:
        policy = os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0)
        os.sched_setscheduler(pid, policy, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        print(f"bringup: {name}: SCHED_FIFO priority {priority} not set ({exc})", file=sys.stderr)


def _compose(run: Run):
    """The simulator and the controller of a ``--composed`` run, the controller's loop in
    the simulator's (:class:`arm_control.composed.ComposedLoop`)."""
    from arm_control.composed import ComposedLoop

    sim = node_class("simulator")(composed=True)
    try:
        ctl = node_class("controller")(composed=True)
    except Exception:
        sim.destroy_node()
        raise
    composed = ComposedLoop(sim.core, ctl.loop)
    ctl.attach(composed, sim.handoff)
    sim.attach(composed, ready=ctl.ready_for_states)
    return [ctl, sim]


def _run_processes(run: Run) -> int:
    import rclpy

    env = dict(os.environ)
    procs: dict[str, subprocess.Popen] = {}
    out = subprocess.DEVNULL if run.args.quiet else None
    from rclpy.exceptions import ParameterException
    from rclpy.signals import SignalHandlerOptions

    from arm_msgs_py.spin import (
        REALTIME_SWITCH_INTERVAL,
        CallbackGuard,
        StopFlag,
        apply_executor_priority,
        stop_nodes,
    )

    flag = StopFlag()
    if run.local and run.args.realtime:  # the process's setting, as the simulator's main makes it
        sys.setswitchinterval(min(sys.getswitchinterval(), REALTIME_SWITCH_INTERVAL))
        # this process's writers hand each sample to Fast DDS's own sending thread: rclpy
        # holds the interpreter lock through a publish, and a synchronous send that blocks
        # (a dead interface) would hold it from the stepping thread (docs/realtime.md); the
        # nodes it starts keep the default (env was copied above)
        os.environ.setdefault(PUBLICATION_MODE, "ASYNCHRONOUS")
        # and the DDS threads rclpy.init makes (they deliver the setpoints) inherit the
        # executor thread's priority: a normal thread is preempted by the recorder
        from arm_msgs_py.handoff import set_fifo_priority

        error = set_fifo_priority(run.executor_priority)
        if error is not None:
            print(f"bringup: {error}", file=sys.stderr)
    rclpy.init(
        args=run.ros_args if run.local else ["--ros-args"],
        signal_handler_options=SignalHandlerOptions.NO,
    )
    local = []
    if run.local:
        try:
            local = _compose(run)
        except (ValueError, ParameterException) as exc:
            print(f"bringup: {exc}", file=sys.stderr)
            rclpy.try_shutdown()
            return 2
    watcher = _Watcher(rclpy.create_node("bringup"), run.changes)
    for node in local:  # one executor for this process: the watcher's
        watcher.executor.add_node(node)
    # the executor thread takes the interpreter lock the stepping thread needs: in real time
    # no other process may preempt it while it holds it (docs/realtime.md)
    apply_executor_priority(local)
    guard = CallbackGuard(watcher.node.get_logger())
    t0 = time.monotonic()
    failed = []
    reached = False
    local_status = 0
    try:
        for name in run.nodes:
            if name in run.local:
                continue
            cmd = [*run.commands[name], *run.ros_args]
            procs[name] = subprocess.Popen(
                cmd, env=env, stdout=out, stderr=None, start_new_session=True
            )
            if run.args.realtime and name == "trajectory":
                _realtime_process(procs[name].pid, run.trajectory_priority, name)
        deadline = t0 + run.args.timeout
        while time.monotonic() < deadline:
            if flag.stop:
                print("bringup: interrupted", file=sys.stderr)
                break
            guard.spin_once(watcher.executor, 0.05)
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
                f"bringup: timed out after {run.args.timeout:g} s wall at sim time {watcher.sim_time:.3f} s",
                file=sys.stderr,
            )
    except KeyboardInterrupt:
        print("bringup: interrupted", file=sys.stderr)
    finally:
        # the graph first (the nodes here among it: their last messages acknowledged by the
        # recorder before it goes), then the recorder
        _signal_out({k: p for k, p in procs.items() if k != "recorder"})
        if local:
            local_status = stop_nodes(watcher.executor, local)
        _signal_out({k: p for k, p in procs.items() if k == "recorder"})
        wall = time.monotonic() - t0  # shutdown and the bag's finishing included
        watcher.close()
        rclpy.try_shutdown()
    statuses = {n: p.returncode for n, p in procs.items()}
    statuses.update({n: local_status for n in run.local})
    _summary(run, watcher, wall, statuses, reached)
    bad = [n for n, c in statuses.items() if c not in (0, -signal.SIGINT)]
    return 0 if reached and not bad and not failed else 1


def _run_in_process(run: Run) -> int:
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from arm_msgs_py.spin import (
        REALTIME_SWITCH_INTERVAL,
        CallbackGuard,
        StopFlag,
        make_executor,
        stop_nodes,
    )

    if run.args.realtime:  # the process's setting, as the simulator's main makes it
        sys.setswitchinterval(min(sys.getswitchinterval(), REALTIME_SWITCH_INTERVAL))
    flag = StopFlag()
    rclpy.init(args=run.ros_args, signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    t0 = time.monotonic()
    reached = False
    status = 0
    try:
        try:
            for name in run.nodes:
                nodes.append(node_class(name)())
        except (ValueError, ParameterException) as exc:
            print(f"bringup: {exc}", file=sys.stderr)
            return 2
        watcher = _Watcher(rclpy.create_node("bringup"), run.changes)
        watcher.executor.remove_node(watcher.node)  # one executor for everything in-process
        executor = make_executor("events")
        for node in [*nodes, watcher.node]:
            executor.add_node(node)
        deadline = t0 + run.args.timeout
        guard = CallbackGuard(watcher.node.get_logger())
        try:
            while rclpy.ok() and time.monotonic() < deadline and not flag.stop:
                guard.spin_once(executor, 0.05)
                watcher.poll()
                if watcher.stopped:
                    reached = watcher.sim_time >= run.duration - 1e-9
                    break
        except (KeyboardInterrupt, ExternalShutdownException):
            print("bringup: interrupted", file=sys.stderr)
        status = stop_nodes(executor, nodes)
        wall = time.monotonic() - t0
        _summary(run, watcher, wall, {n: status for n in run.nodes}, reached)
        watcher.node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0 if reached and status == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
