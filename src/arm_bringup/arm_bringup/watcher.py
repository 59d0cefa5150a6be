"""Bringup's own node: it follows the simulator's /diagnostics for the stop and the
summary, and makes the timed parameter changes (``bringup.set_parameters``)."""

from __future__ import annotations

import sys
import time

from arm_msgs_py import diagnostics as diag

__all__ = ["Watcher"]


class Watcher:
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
