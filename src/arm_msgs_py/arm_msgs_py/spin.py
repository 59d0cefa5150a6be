"""Running nodes: one executor, clean shutdown on SIGINT and SIGTERM (exit 0)."""

from __future__ import annotations

import os
import re
import signal
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from arm_msgs_py.realtime import ProcessPolicy, configure_process
from arm_msgs_py.ros_args import params_file_problems

__all__ = [
    "CallbackGuard",
    "DDS_PROFILE",
    "SUPERVISOR_ENV",
    "die_with_supervisor",
    "apply_dds_defaults",
    "StopFlag",
    "apply_executor_priority",
    "destroy_nodes",
    "log_at",
    "stop_nodes",
    "drain",
    "flush_publishers",
    "make_executor",
    "run_nodes",
]

DRAIN_LIMIT_S = 1.0  # the longest a stopping node may keep taking what is still queued


class StopFlag:
    """SIGINT/SIGTERM set a flag that the spin loop checks between callbacks, so a
    node is never shut down in the middle of a callback (rclpy's own handlers
    would invalidate the context under a running callback)."""

    def __init__(self) -> None:
        self.stop = False
        self.signal: int | None = None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame) -> None:
        self.stop = True
        self.signal = signum


SUPERVISOR_ENV = "ARM_SUPERVISOR_PID"  # set by bringup for the processes it starts


def die_with_supervisor() -> None:
    """A process that bringup started stops (SIGTERM: a clean stop, a bag finished)
    when bringup dies, however it dies (SIGKILL included): Linux's parent-death signal.
    Call it once the stop flag handles SIGTERM.  Nothing without the environment
    variable (a node run on its own) or off Linux."""
    supervisor = os.environ.get(SUPERVISOR_ENV, "")
    if not supervisor.isdigit() or not sys.platform.startswith("linux"):
        return
    import ctypes

    PR_SET_PDEATHSIG = 1
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        return
    if os.getppid() != int(supervisor):  # it died before the signal was asked for
        os.kill(os.getpid(), signal.SIGTERM)


def make_executor(kind: str = "events"):
    """The EventsExecutor (much faster; spun with a timeout so signals are seen) or
    the single-threaded one."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


DDS_PROFILE = Path(__file__).with_name("dds") / "fastdds_local.xml"
PROFILE_ENV = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def apply_dds_defaults(env: dict | None = None) -> None:
    """Give this process (or ``env``, for the processes it starts) the arm nodes' default
    Fast DDS profile (``dds/fastdds_local.xml``: 10 ms heartbeats on reliable writers),
    unless a profile is named already.  Call it before ``rclpy.init``."""
    env = os.environ if env is None else env
    if not any(env.get(k) for k in PROFILE_ENV) and DDS_PROFILE.is_file():
        env[PROFILE_ENV[0]] = str(DDS_PROFILE)


def run_nodes(
    factories: Sequence[Callable[[], Node]],
    args: Sequence[str] | None = None,
    executor_kind: str = "events",
    until: Callable[[], bool] | None = None,
    policy: Callable[[list[str]], ProcessPolicy] | None = None,
) -> int:
    """Init rclpy, build the nodes, spin until shutdown (or ``until()``), clean up.

    A node whose construction fails (bad parameters) prints the reason and the
    process exits with status 2.  ``policy(args)``: the real-time set-up of this
    process (:mod:`arm_msgs_py.realtime`), from the parameters the nodes will read; a
    process-wide setting, so it is the process's ``main`` that asks for it, never a node.
    """
    args = list(args) if args is not None else list(sys.argv)
    problems = params_file_problems(args)
    if problems:  # before rcl, which would say "Couldn't parse params file" and no more
        for line in problems:
            print(f"error: {line}", file=sys.stderr)
        return 2
    if policy is not None:
        for problem in configure_process(policy(args)):
            print(f"warning: {problem}", file=sys.stderr)
    apply_dds_defaults()
    flag = StopFlag()
    die_with_supervisor()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []
    status = 0
    try:
        try:
            for factory in factories:
                nodes.append(factory())
        except (ValueError, ParameterException) as exc:  # a bad parameter: its reason
            print(f"error: {exc}", file=sys.stderr)
            return 2
        executor = make_executor(executor_kind)
        for node in nodes:
            executor.add_node(node)
        apply_executor_priority(nodes)
        guard = CallbackGuard(nodes[0].get_logger() if nodes else None)
        while rclpy.ok() and not flag.stop and not (until is not None and until()):
            guard.spin_once(executor, 0.05)
        status = stop_nodes(executor, nodes, destroy=False)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        status = max(status, destroy_nodes(nodes))
        rclpy.try_shutdown()
    return status


def apply_executor_priority(nodes: Sequence[Node]) -> int:
    """Run the calling thread (the one that spins the executor) under SCHED_FIFO at the
    highest ``executor_priority`` the nodes ask for (a real-time simulator, a controller
    with ``realtime_priority``); says so once if it cannot.  Returns the priority set."""
    from arm_msgs_py.realtime import set_fifo

    wanted = max((int(getattr(n, "executor_priority", 0)) for n in nodes), default=0)
    if wanted <= 0:
        return 0
    error = set_fifo(wanted)
    if error is not None:
        nodes[0].get_logger().warning(f"executor thread: {error}")
        return 0
    return wanted


class DdsFollower:
    """:class:`arm_msgs_py.realtime.DdsThreads` polled from the executor's loop of the
    process that runs the loop (bringup composed, or in-process): Fast DDS's receive
    threads get the executor thread's SCHED_FIFO priority (none if it has none), as they
    appear; says once which, and once why not.  Not in a process of a separate node: with
    every DDS thread of the simulator, the controller and the trajectory under SCHED_FIFO
    the loop took both cores and the recorder and the bridge starved (a soak's
    diagnostics stopped); with the simulator's and the controller's receive threads only,
    the recorder fell behind and every writer repaired it (docs/realtime.md)."""

    def __init__(self, logger) -> None:
        from arm_msgs_py.realtime import DdsThreads

        self.threads = DdsThreads()
        self.logger = logger
        self.told = self.warned = False

    def poll(self) -> None:
        promoted = self.threads.poll(time.monotonic())
        if self.logger is None:
            return
        if promoted and not self.told:
            self.told = True
            self.logger.info(f"Fast DDS threads under SCHED_FIFO: {', '.join(sorted(promoted))}")
        if self.threads.problems and not self.warned:
            self.warned = True
            self.logger.warning(
                f"Fast DDS threads left at normal priority: {self.threads.problems[0]}"
            )


class CallbackGuard:
    """``spin_once`` that survives a callback it cannot trust: one that rclpy itself runs on
    a message from outside (its TimeSource takes any /clock: a negative one raises in
    rclpy's own code, and would end the process).  The error is logged with its reason,
    once a second per kind, and counted (:attr:`errors`); the node runs on.  Our own
    callbacks refuse bad input with a reason before it gets this far (and tests hold
    them to it: tests/test_fuzz_live.py fails on any such log line)."""

    PREFIX = "a callback failed"

    def __init__(self, logger) -> None:
        self.logger = logger
        self.errors = 0

    def spin_once(self, executor, timeout: float) -> None:
        try:
            executor.spin_once(timeout_sec=timeout)
        except (ValueError, TypeError, OverflowError, KeyError, IndexError, RuntimeError) as exc:
            self.errors += 1
            message = f"{self.PREFIX} ({type(exc).__name__}: {exc}); the message is dropped, the node runs on"
            if self.logger is not None:
                self.logger.error(message, throttle_duration_sec=1.0)
            else:
                print(message, file=sys.stderr)


ACK_LIMIT_S = 3.0  # the longest a stopping node waits for its messages to be acknowledged


def flush_publishers(nodes: Sequence[Node], limit: float = ACK_LIMIT_S) -> bool:
    """Wait until every reliable subscriber (the recorder) has acknowledged every message
    the nodes published, at most ``limit`` seconds in all: a writer that goes away takes
    the messages it still had to repair with it.  True if all were acknowledged."""
    from rclpy.duration import Duration

    end = time.monotonic() + limit
    ok = True
    for node in nodes:
        for pub in list(node.publishers):
            left = end - time.monotonic()
            if left <= 0.0:
                return False
            try:
                ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
            except Exception:  # a publisher already gone, or an rmw without acks
                ok = False
    return ok


def stop_nodes(executor, nodes: Sequence[Node], destroy: bool = True) -> int:
    """The one shutdown sequence of a process's nodes: wait (bounded) until the recorder
    has acknowledged every message, spinning so that a recorder in this process can;
    let the recorder take what is still queued; destroy the nodes, the last built first.
    Returns 1 if a node failed to stop, else 0.  A node with a ``quiesce()`` (the
    real-time simulator: its stepping thread and its publishing thread) is quiesced
    first, so that everything it stepped is published before the flush."""
    for node in nodes:
        quiesce = getattr(node, "quiesce", None)
        if quiesce is not None:
            quiesce()
    end = time.monotonic() + ACK_LIMIT_S
    while time.monotonic() < end and not flush_publishers(nodes, 0.05):
        executor.spin_once(timeout_sec=0.01)
    drain(executor, nodes)
    return destroy_nodes(nodes) if destroy else 0


def destroy_nodes(nodes: list[Node]) -> int:
    """Destroy the nodes, the last built first (each once: the list is emptied); 1 if one
    raised (the others are still destroyed), else 0."""
    status = 0
    while nodes:
        node = nodes.pop()
        try:
            node.destroy_node()
        except Exception as exc:  # keep destroying the others
            print(f"error while stopping {node.get_name()}: {exc}", file=sys.stderr)
            status = 1
    return status


def drain(executor, nodes: Sequence[Node], limit: float = DRAIN_LIMIT_S) -> None:
    """Keep spinning, after a stop was asked for, while a node says it still has messages
    to take (``node.drain_pending()``: the recorder, whose bag must get everything that
    was published before the graph stopped), at most ``limit`` seconds."""
    pending = [n for n in nodes if hasattr(n, "drain_pending")]
    end = time.monotonic() + limit
    while pending and rclpy.ok() and time.monotonic() < end:
        if not any(n.drain_pending() for n in pending):
            return
        executor.spin_once(timeout_sec=0.02)


def log_at(logger, level: str, message: str) -> None:
    """Log ``message`` at ``level`` (``info``, ``warning``, ``error``), as a pure core asks.
    One call site per severity: rclpy refuses a call site whose severity changes."""
    if level == "error":
        logger.error(message)
    elif level == "warning":
        logger.warning(message)
    else:
        logger.info(message)


class RejectLog:
    """Logs each kind of rejection at once, and repeats of one kind at most once a
    period (a flood of bad messages must not flood the log, nor hide a new reason).
    The kind is the reason with its numbers taken out."""

    def __init__(self, logger, period: float = 1.0) -> None:
        self._logger = logger
        self._period = period
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._digits = re.compile(r"[-+]?\d[\d.e+-]*")

    def __call__(self, reason: str) -> None:
        kind = self._digits.sub("#", reason)
        now = time.monotonic()
        last = self._last.get(kind)
        if last is not None and now - last < self._period:
            self._suppressed[kind] = self._suppressed.get(kind, 0) + 1
            return
        more = self._suppressed.pop(kind, 0)
        self._last[kind] = now
        self._logger.warning(
            f"rejected: {reason}" + (f" (and {more} more like it)" if more else "")
        )
