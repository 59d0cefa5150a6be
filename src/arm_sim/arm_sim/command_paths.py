"""How the simulator's core gets its commands: one object per way of running.

A :class:`~arm_sim.simulator_node.SimulatorNode` is built with the command path it
runs in, as ros2_control's controller manager owns the read -> update -> write of
its loop: the node converts messages and publishes, the path decides where the
commands come from and what drives the core.

* :class:`DdsCommands` (``separate``, the default): the commands come over
  ``/arm/joint_commands`` from a controller in another process (or in the same
  process, on the same executor); the state goes out and the answer comes back
  through DDS.
* ``arm_control.composition.InLoopCommands`` (``composed``): the controller's loop
  runs inside the simulator's tick, the command path never leaves it.

A path is opened once by the node (:meth:`CommandPath.open`), after its core and
its outbox exist; the node never asks which path it has.
"""

from __future__ import annotations

import time

from sensor_msgs.msg import JointState

from arm_msgs_py import diagnostics as diag
from arm_msgs_py import names
from arm_msgs_py.cdr import read_joint_state
from arm_msgs_py.parse import MessageError, parse_command
from arm_msgs_py.ros_qos import CONTROL_QOS
from arm_msgs_py.sources import GraphSources

__all__ = ["CommandPath", "DdsCommands", "publisher_nodes"]


def publisher_nodes(node, topic: str) -> list[str]:
    """The full names of the nodes publishing ``topic`` (in ``node``'s namespace)."""
    resolved = node.resolve_topic_name(names.local(topic))
    return sorted(
        f"{i.node_namespace.rstrip('/')}/{i.node_name}"
        for i in node.get_publishers_info_by_topic(resolved)
    )


class CommandPath:
    """The simulator's side of a loop (see the module doc).  Every method but
    :meth:`open` and :meth:`graph_check` is called under the core's lock."""

    name = "?"  # on /diagnostics (diag.LOOP)

    def open(self, node) -> None:
        """Called once by the node, with its ``core`` and its outbox in place."""
        self.node = node
        self.core = node.core

    def ready(self) -> bool:
        """The commanding side of the start (the simulator also waits for its subscribers)."""
        return True

    def tick(self) -> None:
        """One real-time period (the stepping thread)."""
        self.core.realtime_tick()

    def watch(self, ready: bool) -> None:
        """The wall-clock watch (the start, the fault)."""
        self.core.watch(ready)

    def state(self, stamp_ns: int, q, qd) -> None:
        """The core published this state (the physics goes on: copy what is kept)."""

    def graph_check(self) -> tuple[str, str] | None:
        """(level, line) to log when the graph around the path changed, else None
        (the executor thread, off the loop)."""
        return None

    @property
    def fault_reason(self) -> str | None:
        """Why the path refuses what it hears right now (None: it does not)."""
        return None

    def diagnostics(self) -> dict:
        return {diag.LOOP: self.name}


class DdsCommands(CommandPath):
    """Commands over ``/arm/joint_commands`` (read raw, decoded by
    :mod:`arm_msgs_py.cdr`: no rclpy message is built per command)."""

    name = "separate"

    def open(self, node) -> None:
        super().open(node)
        self.commanders = GraphSources(names.COMMANDS, "the controller", node.graph)
        self.sub = node.create_subscription(
            JointState, names.local(names.COMMANDS), self._on_bytes, CONTROL_QOS, raw=True
        )

    def ready(self) -> bool:
        # lockstep steps on commands: a controller must be there to give them
        return not self.core.lockstep or self.sub.get_publisher_count() > 0

    def watch(self, ready: bool) -> None:
        # lockstep faults when the controller is gone from the graph, not on a wait
        self.core.watch(ready, controller=self.sub.get_publisher_count() > 0)

    def graph_check(self) -> tuple[str, str] | None:
        sources = self.commanders
        for sender, foreign in sources.untold():  # one line a call
            who = ", ".join(publisher_nodes(self.node, names.COMMANDS)) or "a node gone since"
            return "warning", sources.refusal_line(sender, foreign, f"one of {who}")
        return None

    def diagnostics(self) -> dict:
        return {
            diag.LOOP: self.name,
            diag.COMMAND_PUBLISHERS: self.sub.get_publisher_count(),
            diag.FOREIGN_COMMANDS: self.commanders.refused,
        }

    def _on_bytes(self, data: bytes) -> None:
        node, core = self.node, self.core
        try:
            msg = read_joint_state(data, names.COMMANDS)
            if not self.commanders.take(msg.header.frame_id, time.monotonic()):
                return  # not this graph's controller: counted, never applied
            stamp_ns, tau = parse_command(msg, node.joint_names)
        except MessageError as exc:
            core.reject()
            node.reject_log(f"command: {exc}")
            return
        reason = core.command(stamp_ns, tau)
        node.publish_pending()  # lockstep: the state it stepped to, off the core's lock
        if reason is not None:
            node.reject_log(f"command: {names.COMMANDS}: {reason}")
