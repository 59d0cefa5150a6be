"""Bringup's own node: it follows the simulator's /diagnostics for the stop and the
summary, and makes the timed parameter changes (``bringup.set_parameters``)."""

from __future__ import annotations

import sys
import time

from arm_msgs_py import diagnostics as diag
from arm_sim.stepping import TIME_EPS

__all__ = ["Watcher"]


class Watcher:
    """A small node on its own executor that follows the simulator's /diagnostics
    (1 Hz, and at once when it holds or reaches its stop time), for the stop and the
    summary: it does not wake for every tick as a /clock subscriber would.

    Timed parameter changes (``bringup.set_parameters``), in lockstep: the simulator
    holds the state of the first tick at or after each change's time (its ``hold_at``,
    which :class:`~arm_bringup.plan.Run` sets); the watcher makes the changes due, and
    when every node has answered, takes that time out of ``hold_at``: the held state
    goes out, and the change lands on that tick in every run, as offline.  In real time
    nothing can wait: the changes are made when a state at or after their time is heard
    (the simulator counts this reader among those it waits for)."""

    def __init__(self, node, changes=(), hold: bool = False, graph: str = "") -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from arm_msgs_py import names
        from arm_msgs_py.ros_qos import VIEW_QOS
        from arm_msgs_py.spin import make_executor

        self.node = node
        self.graph = graph  # the run's identity: another graph's reports are not its own
        self.sim_time = 0.0
        self.rate = 0.0
        self.stopped = False
        self.faults = 0  # the simulator's command timeouts
        self.setpoint_timeouts = 0  # the controller's setpoint waits that timed out
        self.simulator_values: dict[str, str] = {}  # its newest /diagnostics values
        self.node.create_subscription(
            DiagnosticArray, names.local(names.DIAGNOSTICS), self._on_diagnostics, VIEW_QOS
        )
        self.changes = sorted(changes, key=lambda c: c.t)
        self.hold = bool(hold) and bool(self.changes)
        self.held_at: float | None = None  # the simulator holds a state at this time
        self._pending: list | None = None  # the changes sent at a hold, not all answered
        self.state_sub = None
        if self.changes:
            from rclpy.parameter_client import AsyncParameterClient

            nodes = {c.node for c in self.changes} | ({"simulator"} if self.hold else set())
            self.clients = {n: AsyncParameterClient(node, n) for n in sorted(nodes)}
        if self.changes and not self.hold:
            # sim time from the states' stamps (read raw: only the stamp)
            from sensor_msgs.msg import JointState

            from arm_msgs_py.ros_qos import CONTROL_QOS

            self._subscribe = lambda: self.node.create_subscription(
                JointState, names.local(names.JOINT_STATES), self._on_state, CONTROL_QOS, raw=True
            )
        self.executor = make_executor("events")
        self.executor.add_node(node)

    def poll(self) -> None:
        """Requests go only to services that are discovered (a request sent before would be
        lost): in real time the states are heard once they are; at a hold, the changes due
        are sent once they are, and the hold is let go once every change is answered."""
        if not self.changes and self._pending is None and self.held_at is None:
            return
        if not all(c.services_are_ready() for c in self.clients.values()):
            return
        if not self.hold:
            if self.state_sub is None:
                self.state_sub = self._subscribe()
            return
        if self.held_at is not None and self._pending is None:
            self._pending = self._send_due(self.held_at)
        if self._pending is not None and all(f.done() for f in self._pending):
            self._pending = None
            self._release(self.held_at)

    def _send_due(self, t: float) -> list:
        from rclpy.parameter import Parameter

        futures = []
        while self.changes and t >= self.changes[0].t - TIME_EPS:
            c = self.changes.pop(0)
            future = self.clients[c.node].set_parameters([Parameter(c.name, value=c.value)])
            sent = time.monotonic()
            future.add_done_callback(lambda f, c=c, t=t, w=sent: self._changed(c, t, w, f))
            futures.append(future)
        return futures

    def _release(self, t: float) -> None:
        """Take ``t`` (and what is before it) out of the simulator's ``hold_at``."""
        from rclpy.parameter import Parameter

        later = [float(x) for x in sorted({c.t for c in self.changes if c.t > t + TIME_EPS})]
        future = self.clients["simulator"].set_parameters(
            [Parameter("hold_at", Parameter.Type.DOUBLE_ARRAY, later)]  # (typed: it may be [])
        )
        future.add_done_callback(lambda f, t=t: self._released(t, f))
        self.held_at = None

    def _released(self, t: float, future) -> None:
        try:
            result = future.result().results[0]
            ok, reason = result.successful, result.reason
        except Exception as exc:  # the service failed: the simulator stays held, say so
            ok, reason = False, str(exc)
        if not ok:
            print(
                f"bringup: t = {t:.3f} s: the simulator's hold not let go ({reason})",
                file=sys.stderr,
            )

    def _on_state(self, data: bytes) -> None:
        from arm_msgs_py.cdr import header_stamp_ns

        try:
            t = header_stamp_ns(data) * 1e-9
        except ValueError:
            return  # not ours to reject: the controller counts malformed states
        self._send_due(t)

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
        if ctrl is not None and ctrl.values.get(diag.GRAPH, self.graph) in (self.graph, "?"):
            self.setpoint_timeouts = int(
                ctrl.number(diag.SETPOINT_WAITS_TIMED_OUT, self.setpoint_timeouts)
            )
        status = statuses.get(diag.status_name(diag.SIMULATOR))
        if status is None or status.values.get(diag.GRAPH, self.graph) != self.graph:
            return  # none, or another graph's simulator on the domain
        self.faults = int(status.number(diag.COMMAND_FAULTS, self.faults))
        self.simulator_values = status.values  # the newest: the figures of the summary
        self.sim_time = max(self.sim_time, status.number(diag.SIM_TIME, 0.0))
        if self.hold and status.message == diag.HOLDING and self._pending is None:
            self.held_at = status.number(diag.SIM_TIME, 0.0)  # (a stale report: let go again)
        self.rate = status.number(diag.TICKS_PER_S, self.rate)
        self.stopped = self.stopped or status.message == diag.STOPPED

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()
