"""The real-time policy, in one place (pure: os, sys, yaml only).

A 1 kHz loop in Python holds only if the threads that take the interpreter lock
from it cannot be preempted while they hold it (rclpy holds the lock through a
whole ``publish``), so every thread of the loop runs SCHED_FIFO, just below the
stepping thread, and every process of the loop is set up the same way before
``rclpy.init`` (docs/realtime.md):

* :data:`PRIORITY_BELOW` is the one table of thread priorities, each named by
  its role and given as an offset below the simulator's ``realtime_priority``
  (the stepping thread's, 50 by default as ros2_control's update loop);
* :func:`priority` turns a role into a priority (0: normal scheduling);
* :func:`set_fifo` puts a thread (or another process) under SCHED_FIFO, with
  SCHED_RESET_ON_FORK so that nothing it starts inherits it;
* :func:`configure_process` is what every entry point calls for the process it
  is: the interpreter's switch interval, the publication mode of Fast DDS, and
  the priority of the calling thread (the threads it makes do not inherit it:
  SCHED_RESET_ON_FORK applies to threads too);
* :class:`DdsThreads` gives Fast DDS's receive threads of the composed process the
  priority of the thread that spins the executor, as they appear: a thread made by a
  SCHED_FIFO thread with SCHED_RESET_ON_FORK starts at normal priority, so they do not
  inherit it, and a normal process that preempts one while it holds a mutex the executor
  waits on stalls the loop;
* :func:`effective_mode` reads the ``mode`` a node will run with from the same
  ``--ros-args`` it will read (``--params-file``, ``-p mode:=realtime``), so a
  params file that says ``mode: realtime`` gets the same set-up as a flag.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass

from arm_msgs_py.paramspec import flatten

__all__ = [
    "PRIORITY_BELOW",
    "PUBLICATION_MODE_ENV",
    "SWITCH_INTERVAL_S",
    "DdsThreads",
    "ProcessPolicy",
    "configure_process",
    "effective_parameters",
    "effective_mode",
    "name_thread",
    "priority",
    "set_fifo",
]

# the interpreter's switch interval [s] in a process with a real-time thread: a thread
# waiting for the interpreter lock gets it within a quarter of a 1 ms period
SWITCH_INTERVAL_S = 2.5e-4
# rmw_fastrtps: SYNCHRONOUS (Jazzy's default) | ASYNCHRONOUS (Fast DDS's own sending thread)
PUBLICATION_MODE_ENV = "RMW_FASTRTPS_PUBLICATION_MODE"

# every thread of the real-time loop, by role: how far below the stepping thread it runs
PRIORITY_BELOW: dict[str, int] = {
    "stepping": 0,  # the simulator's DeadlineLoop (composed: the controller's update too)
    "publishing": 1,  # the hand-off thread that publishes a tick's messages
    "controller": 1,  # a separate controller's executor: it answers every state
    "executor": 2,  # the simulator's executor (commands; composed: setpoints, parameters)
    "dds": 2,  # Fast DDS's threads of a composed process (they deliver the setpoints)
    "trajectory": 3,  # the trajectory process: it feeds every tick's setpoint
}


def priority(role: str, base: int) -> int:
    """The SCHED_FIFO priority of ``role`` below a stepping thread at ``base`` (0: normal
    scheduling, also when ``base`` is 0)."""
    if role not in PRIORITY_BELOW:
        raise KeyError(f"real-time role {role!r}: one of {sorted(PRIORITY_BELOW)}")
    if base <= 0:
        return 0
    return max(1, int(base) - PRIORITY_BELOW[role])


def set_fifo(prio: int, pid: int = 0) -> str | None:
    """Run the calling thread (``pid`` 0) or process ``pid`` under SCHED_FIFO at ``prio``
    (Linux; 0: leave it), reset on fork.  Returns None, or why it could not."""
    if prio <= 0:
        return None
    try:
        policy = os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0)
        os.sched_setscheduler(pid, policy, os.sched_param(int(prio)))
    except (AttributeError, OSError) as exc:
        return f"SCHED_FIFO priority {prio} not set ({exc}): normal scheduling"
    return None


def fifo_priority(tid: int = 0) -> int:
    """The SCHED_FIFO priority of thread ``tid`` (0: the calling one); 0 if it is not
    under SCHED_FIFO."""
    try:
        policy = os.sched_getscheduler(tid) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
        if policy != os.SCHED_FIFO:
            return 0
        return os.sched_getparam(tid).sched_priority
    except (AttributeError, OSError):
        return 0


def name_thread(name: str) -> None:
    """Give the calling thread ``name`` in the kernel (``/proc/<pid>/task/<tid>/comm``,
    15 characters), so that ``top -H``, ``ps -L`` and the soak's per-thread rows tell the
    loop's threads apart (Linux; nothing elsewhere)."""
    try:
        with open(f"/proc/self/task/{threading.get_native_id()}/comm", "w") as fh:
            fh.write(name[:15])
    except OSError:
        pass


def thread_names(task_dir: str = "/proc/self/task") -> dict[int, str]:
    """The threads of this process: {tid: name} (Linux; {} elsewhere)."""
    out = {}
    try:
        tids = os.listdir(task_dir)
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"{task_dir}/{tid}/comm") as fh:
                out[int(tid)] = fh.read().strip()
        except (OSError, ValueError):
            continue  # a thread that ended meanwhile
    return out


class DdsThreads:
    """Fast DDS's receive threads of this process (``dds.shm.*``, ``dds.udp.*``) under
    SCHED_FIFO at the priority of the thread that calls :meth:`poll` (the executor's), once
    each, as they appear (Fast DDS starts some on discovery): the executor waits on the
    mutexes they hold, and a normal process that preempts one stalls the loop.

    The asynchronous sender (``dds.asyn.*``) and the event thread (``dds.ev.*``) stay at
    normal priority: under SCHED_FIFO the sender took 65 % of a core and the composed loop
    went to 4.6 % late ticks in its first minute of the soak (docs/realtime.md)."""

    PREFIXES = ("dds.shm.", "dds.udp.")
    PERIOD_S = 1.0  # how often poll looks for new threads

    def __init__(self) -> None:
        self.done: set[int] = set()
        self.next = 0.0
        self.problems: list[str] = []  # the first reason a thread could not be promoted

    def poll(self, now: float) -> list[str]:
        """Promote the new DDS threads (at most every PERIOD_S of ``now``, monotonic [s])
        if the calling thread is under SCHED_FIFO; their names."""
        if now < self.next:
            return []
        self.next = now + self.PERIOD_S
        prio = fifo_priority()
        if prio <= 0:
            return []
        promoted = []
        for tid, name in thread_names().items():
            if tid in self.done or not name.startswith(self.PREFIXES):
                continue
            self.done.add(tid)
            error = set_fifo(prio, tid)
            if error is None:
                promoted.append(name)
            elif not self.problems:
                self.problems.append(f"{name}: {error}")
        return promoted


@dataclass(frozen=True)
class ProcessPolicy:
    """How one process of the graph is set up before ``rclpy.init``."""

    realtime: bool
    thread_priority: int = 0  # the calling thread's (and the DDS threads' it makes)
    asynchronous_publication: bool = False  # Fast DDS sends from its own thread

    @classmethod
    def for_process(cls, realtime: bool, base: int, composed: bool = False) -> ProcessPolicy:
        """The policy of a process of the loop: composed (the controller inside the
        simulator) publishes asynchronously, and its DDS threads deliver the setpoints."""
        if not realtime:
            return cls(False)
        return cls(
            True,
            thread_priority=priority("dds", base) if composed else 0,
            asynchronous_publication=composed,
        )


def configure_process(policy: ProcessPolicy, env: dict | None = None) -> list[str]:
    """Apply ``policy`` to this process (call it before ``rclpy.init``); returns what
    could not be done (no permission for SCHED_FIFO), one reason each.

    * the switch interval, so that the stepping thread gets the interpreter lock back
      within a quarter period;
    * ``RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS`` (unless it is set already): a send
      that blocks never holds the interpreter lock from the stepping thread;
    * SCHED_FIFO for the calling thread, reset on fork (for the threads it makes too: the
      DDS threads get theirs from :class:`DdsThreads`).
    """
    env = os.environ if env is None else env
    problems = []
    if not policy.realtime:
        return problems
    sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL_S))
    if policy.asynchronous_publication:
        env.setdefault(PUBLICATION_MODE_ENV, "ASYNCHRONOUS")
    error = set_fifo(policy.thread_priority)
    if error is not None:
        problems.append(error)
    return problems


def _section(doc, node: str) -> dict:
    """The parameters a node named ``node`` takes from one params file (``/**`` first,
    then its own section, by name or by fully qualified name), flattened to dotted names."""
    out: dict = {}
    if not isinstance(doc, dict):
        return out
    for key in ("/**", "**", node, f"/{node}"):
        sec = doc.get(key)
        if isinstance(sec, dict) and isinstance(sec.get("ros__parameters"), dict):
            out.update(flatten(sec["ros__parameters"]))
    return out


def effective_parameters(args: Sequence[str], node: str) -> dict:
    """The parameters the ROS arguments ``args`` give a node named ``node``, in rcl's
    order (params files in turn, then ``-p`` overrides); a file that cannot be read is
    left to rcl, which says so.  Only the arguments after ``--ros-args``."""
    import yaml

    out: dict = {}
    args = list(args)
    if "--ros-args" not in args:
        return out
    rest = args[args.index("--ros-args") + 1 :]
    overrides = {}
    i = 0
    while i < len(rest):
        a = rest[i]
        if a == "--":
            break
        if a == "--params-file" and i + 1 < len(rest):
            try:
                with open(rest[i + 1]) as fh:
                    out.update(_section(yaml.safe_load(fh), node))
            except (OSError, yaml.YAMLError):
                pass
            i += 2
            continue
        if a in ("-p", "--param") and i + 1 < len(rest) and ":=" in rest[i + 1]:
            name, _, value = rest[i + 1].partition(":=")
            try:
                overrides[name] = yaml.safe_load(value)
            except yaml.YAMLError:
                overrides[name] = value
            i += 2
            continue
        i += 1
    out.update(overrides)
    return out


def effective_mode(args: Sequence[str], node: str = "simulator") -> str:
    """``lockstep`` or ``realtime``: the ``mode`` the simulator will run with."""
    mode = effective_parameters(args, node).get("mode", "lockstep")
    return mode if mode in ("lockstep", "realtime") else "lockstep"
