"""The controller inside the simulator's tick: the two nodes' paths of one composed loop.

``bringup --composed`` builds one :class:`Composition` and gives its two sides to
the two nodes as they are built, through the registry::

    composition = Composition()
    simulator = node_class("simulator")(path=composition.commands)
    controller = node_class("controller")(path=composition.states)

Each node opens its side when its core is built; the pure
:class:`~arm_control.composed.ComposedLoop` joins the simulator's
:class:`~arm_sim.stepping.SteppingCore` and the controller's
:class:`~arm_control.control_loop.ControlLoop` as soon as both are there
(:attr:`Composition.complete`), and the simulator does not start before.  What
the controller publishes goes into the simulator's outbox, so nothing is
published or logged under the loop's lock, on any thread.
"""

from __future__ import annotations

import contextlib

import numpy as np

from arm_control.composed import ComposedLoop
from arm_control.state_paths import StatePath, log_line
from arm_msgs_py import diagnostics as diag
from arm_sim.command_paths import CommandPath

__all__ = ["Composition", "InLoopCommands", "InSimulatorLoop"]


class Composition:
    """One composed loop's two sides (see the module doc)."""

    def __init__(self) -> None:
        self.commands = InLoopCommands(self)
        self.states = InSimulatorLoop(self)
        self.simulator = None  # the nodes, as they open their sides
        self.controller = None
        self.loop: ComposedLoop | None = None

    @property
    def complete(self) -> bool:
        return self.loop is not None

    def _opened(self) -> None:
        if self.loop is None and self.simulator is not None and self.controller is not None:
            self.loop = ComposedLoop(self.simulator.core, self.controller.loop)

    def publish_pending(self) -> None:
        if self.simulator is not None:
            self.simulator.publish_pending()


class InLoopCommands(CommandPath):
    """The simulator's side: the commands come from the controller's loop in its tick."""

    name = "composed"

    def __init__(self, composition: Composition) -> None:
        self.c = composition

    def open(self, node) -> None:
        super().open(node)
        self.c.simulator = node
        self.c._opened()

    def ready(self) -> bool:
        c = self.c
        return c.loop is not None and c.controller.setpoints_ready()

    def tick(self) -> None:
        if self.c.loop is not None:
            self.c.loop.tick()

    def watch(self, ready: bool) -> None:
        if self.c.loop is not None:
            self.c.loop.watch(ready)
        else:
            self.core.watch(False)

    def state(self, stamp_ns: int, q, qd) -> None:
        if self.c.loop is not None:
            self.c.loop.state(stamp_ns, q, qd)


class InSimulatorLoop(StatePath):
    """The controller's side: each state handed over in the simulator's tick, the answer
    taken back in it; the topics go out through the simulator's outbox."""

    name = "composed"
    clock_from_loop = True

    def __init__(self, composition: Composition) -> None:
        self.c = composition

    def open(self, node) -> None:
        super().open(node)
        self.c.controller = node
        self.c._opened()

    def lock(self):
        sim = self.c.simulator
        return sim.core.lock if sim is not None else contextlib.nullcontext()

    def now_ns(self) -> int:
        sim = self.c.simulator
        return sim.core.stamp_ns if sim is not None else 0

    def executor_priority(self, configured: int) -> int:
        return 0  # the loop runs on the simulator's stepping thread

    def command(self, stamp_ns: int, tau, columns) -> None:
        self.c.loop.command(stamp_ns, tau)  # to the simulator, in this tick
        if columns is not None:
            columns = tuple(np.array(col) for col in columns)  # the loop reuses its arrays
        node = self.node
        node_errors = node.errors_out  # the labels of the stack that ran this tick
        self.c.simulator.handoff.defer(node.publish, stamp_ns, tau, columns, node_errors)

    def log(self, level: str, message: str, every_tick: bool = False) -> None:
        """Into the simulator's outbox: never logged under the loop's lock."""
        self.c.simulator.handoff.defer(log_line, self.node, level, message, every_tick)

    def setpoint(self, stamp_ns: int, ref) -> None:
        self.c.loop.setpoint(stamp_ns, ref)  # a state waiting for it goes on now
        self.c.publish_pending()

    def watch(self) -> None:
        if self.c.loop is not None:
            self.loop.simulator_stops_at(self.c.simulator.core.stop_time)  # (a parameter)
            self.c.loop.loop_watch()
            self.c.publish_pending()

    def diagnostics(self) -> dict:
        return {diag.LOOP: self.name}
