"""How the controller's loop hears the states: one object per way of running.

A :class:`~arm_control.controller_node.ControllerNode` is built with its state path,
the one object that owns the loop's I/O for that way of running:

* :class:`DdsStates` (``separate``, the default): the states come over
  ``/joint_states``, the commands go out on ``/arm/joint_commands``, the time is the
  node's (``/clock`` with ``use_sim_time``);
* ``arm_control.composition.InSimulatorLoop`` (``composed``): the loop runs in the
  simulator's tick, which hands it each state and takes its answer back.

The node owns its parameters and topics; it never asks which path it has.
"""

from __future__ import annotations

import contextlib
import math
import time

from sensor_msgs.msg import JointState
from std_msgs.msg import String

from arm_msgs_py import diagnostics as diag
from arm_msgs_py import names
from arm_msgs_py.cdr import read_joint_state
from arm_msgs_py.configuration import parse_configuration
from arm_msgs_py.parse import MessageError, parse_joint_state, time_to_ns
from arm_msgs_py.qos import CONFIGURATION_READER, QosSpec
from arm_msgs_py.ros_qos import LATEST_QOS, profile
from arm_msgs_py.sources import SHARED_DEPTH, GraphSources
from arm_msgs_py.spin import log_at
from arm_sim.command_paths import publisher_nodes

__all__ = ["SHARED_DEPTH", "DdsStates", "StatePath", "log_line"]


def log_line(node, level: str, message: str, every_tick: bool) -> None:
    if every_tick:
        node.reject_log(message)
    else:
        log_at(node.get_logger(), level, message)


class StatePath:
    """The controller's side of a loop (see the module doc)."""

    name = "?"  # on /diagnostics (diag.LOOP)
    clock_from_loop = False  # True: the sim time comes with each state (no /clock needed)

    def open(self, node) -> None:
        """Called once by the node, with its ``loop`` and publishers in place."""
        self.node = node
        self.loop = node.loop

    def lock(self):
        """The lock that a change between two ticks takes (a parameter swap)."""
        return contextlib.nullcontext()

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def executor_priority(self, configured: int) -> int:
        """The SCHED_FIFO priority of the thread that answers the states."""
        return configured

    def command(self, stamp_ns: int, tau, columns) -> None:
        """The loop's answer: published (``columns``: the task errors, or None)."""
        self.node.publish(stamp_ns, tau, columns, self.node.errors_out)

    def log(self, level: str, message: str, every_tick: bool = False) -> None:
        """The loop's log line (``every_tick``: throttled by kind)."""
        log_line(self.node, level, message, every_tick)

    def setpoint(self, stamp_ns: int, ref) -> None:
        self.loop.setpoint(stamp_ns, ref)

    def watch(self) -> None:
        """The node's wall-clock watch (a setpoint wait that timed out, a lost simulator)."""
        self.loop.watch()

    @property
    def fault_reason(self) -> str | None:
        return None

    def diagnostics(self) -> dict:
        return {diag.LOOP: self.name}


class DdsStates(StatePath):
    """States over ``/joint_states`` (raw, decoded by :mod:`arm_msgs_py.cdr`)."""

    name = "separate"

    def open(self, node) -> None:
        super().open(node)
        # it listens to states only once its command publisher has matched a subscriber
        # (the simulator: matched on the writer's side, so the first command is delivered)
        # and, with require_setpoint, a setpoint publisher is there: a simulator that waits
        # for its subscribers never starts before commands and setpoints can flow
        self.sub = None
        self.simulators = GraphSources(names.JOINT_STATES, "the simulator", node.opts.graph_id)
        self.senders: dict[str, str] = {}  # graph/instance -> its simulator, as configured
        self.publishers = 0  # of /joint_states (diagnostics)
        self.served = node.opts.graph_id  # the graph its commands name
        # the simulator's configuration: its stop_time (a hold there is no lost simulator)
        node.create_subscription(
            String,
            names.local(names.CONFIGURATION),
            self._on_configuration,
            profile(CONFIGURATION_READER),
        )

    def _on_configuration(self, msg: String) -> None:
        try:
            config = parse_configuration(msg.data)
        except MessageError:
            return  # not ours to judge: the recorder keeps it, analyze reports it
        stop = config.parameters.get("stop_time")
        if config.node != diag.SIMULATOR:
            return
        if config.graph:
            self.senders[config.graph] = config.sender
            if self.simulators.another_graph(config.graph):
                return  # another graph's simulator: its stop is not this one's
        if isinstance(stop, (int, float)) and math.isfinite(stop):
            with self.lock():
                self.loop.simulator_stops_at(float(stop))

    def watch(self) -> None:
        node = self.node
        if self.sub is not None:
            sources = self.simulators
            self.publishers = self.sub.get_publisher_count()
            # named by its configuration (node, pid, host) when that has come in time
            for sender, foreign in sources.untold(self.senders.__contains__, time.monotonic()):
                who = self.senders.get(sender) or "one of " + ", ".join(
                    publisher_nodes(node, names.JOINT_STATES)
                )
                node.get_logger().warning(sources.refusal_line(sender, foreign, who))
            if sources.heard and self.depth < SHARED_DEPTH:
                # one history for every writer of the topic: in a reader one deep,
                # another sender's states would push this graph's out before they
                # are taken
                node.get_logger().info(
                    f"{names.JOINT_STATES} is shared with another sender: its reader "
                    f"keeps {SHARED_DEPTH} states instead of {self.depth}"
                )
                node.destroy_subscription(self.sub)
                self._listen(SHARED_DEPTH)
        if (
            self.sub is None
            and node.pub_cmd.get_subscription_count() > 0
            and node.setpoints_ready()
        ):
            node.get_logger().info("command subscriber matched: listening to states")
            self._listen()
        self.loop.watch()

    def _listen(self, depth: int = 0) -> None:
        # the newest state only: in lockstep one is in flight anyway, and in real time a
        # controller that falls behind answers the newest state instead of a backlog
        depth = self.depth = max(depth, self.node.opts.state_queue_depth)
        qos = LATEST_QOS if depth == 1 else profile(QosSpec("keep_last", depth))
        self.sub = self.node.create_subscription(
            JointState, names.local(names.JOINT_STATES), self._on_bytes, qos, raw=True
        )

    def _on_bytes(self, data: bytes) -> None:
        node, loop = self.node, self.loop
        try:
            msg = read_joint_state(data, names.JOINT_STATES)
        except MessageError as exc:
            node.reject_log(loop.reject(diag.REJECTED_STATES, str(exc)))
            return
        if not self.simulators.take(msg.header.frame_id, time.monotonic()):
            loop.counts[diag.FOREIGN_STATES] += 1  # not this graph's simulator: never answered
            return
        if self.served != self.simulators.graph:  # its first state: answered as the graph's
            self.served = self.simulators.graph
            node.graph_known(self.served)
        try:
            _, q, qd, _ = parse_joint_state(msg, node.joint_names)
        except MessageError as exc:
            node.reject_log(loop.reject(diag.REJECTED_STATES, str(exc)))
            return
        stamp_ns = time_to_ns(msg.header.stamp)
        reason = loop.state(stamp_ns, q, qd, self.now_ns())  # sim time (/clock)
        if reason is not None:
            node.reject_log(f"{names.JOINT_STATES}: {reason}")

    def diagnostics(self) -> dict:
        return {
            diag.LOOP: self.name,
            diag.STATE_PUBLISHERS: self.publishers,
            diag.GRAPH: self.simulators.graph or "?",
        }
