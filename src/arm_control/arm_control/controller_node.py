"""The controller node: task-stack torques for every state, switchable at runtime.

For each /joint_states message (time t_k) it takes the setpoint stamped t_k
(the trajectory node sends it one period ahead, so it is usually there first;
otherwise it waits up to ``setpoint_timeout`` of wall time, then holds the
latest one) and publishes /arm/joint_commands stamped t_k.  The stack and every
gain change with ``ros2 param set``: a bad value is rejected with its reason
and the running stack is untouched; a good one takes effect on the next tick.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from arm_control.node_params import CONTROLLER, OPTION_NAMES
from arm_msgs_py import diagnostics as diag
from arm_msgs_py import names
from arm_msgs_py.cdr import read_joint_state, read_joint_trajectory
from arm_msgs_py.convert import JointStateFiller, TaskErrorsFiller, diagnostics_msg
from arm_msgs_py.parse import MessageError, parse_joint_state, parse_setpoint, time_to_ns
from arm_msgs_py.qos import QosSpec
from arm_msgs_py.ros_params import declare_specs
from arm_msgs_py.ros_qos import CONTROL_QOS, LATEST_QOS, VIEW_QOS, profile
from arm_msgs_py.spin import RejectLog, run_nodes

__all__ = ["ControllerNode", "main"]

# a state may arrive a little before the /clock message of its own time
FUTURE_TOLERANCE_NS = 100_000_000


class ControllerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        self.reject_log = RejectLog(self.get_logger())
        values = declare_specs(self, CONTROLLER.specs, self._on_params)
        self.controller, self.opts, self.setpoints = CONTROLLER.validate(values)
        self.controller.warm_up()  # compiled before the first state, not on it
        self.joint_names = names.joint_names(self.controller.arm.n)
        self.known = names.coordinate_names(self.controller.arm.n)
        self.pub_cmd = self.create_publisher(JointState, names.COMMANDS, CONTROL_QOS)
        self.command_out = JointStateFiller(self.joint_names, ("effort",))
        self._stack_changed()
        self.pub_err = self.create_publisher(JointState, names.TASK_ERRORS, CONTROL_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, VIEW_QOS)
        # both inputs are read raw and decoded by arm_msgs_py.cdr: no rclpy message is built
        self.setpoint_sub = self.create_subscription(
            JointTrajectory, names.SETPOINT, self._on_setpoint_bytes, CONTROL_QOS, raw=True
        )
        # the newest state only: in lockstep one is in flight anyway, and in real-time mode a
        # controller that falls behind answers the newest state instead of a backlog.  With
        # require_setpoint it listens to states only once a setpoint publisher is there, so a
        # simulator that waits for its subscribers never starts before setpoints can flow.
        self.state_sub = None
        if not self.opts["require_setpoint"]:
            self._listen_to_states()
        self.pending = None  # (stamp_ns, t, q, qd, wall time it arrived)
        self.last_state_ns = -1
        self.last_state_wall: float | None = None
        self.simulator_lost = False
        self._publishers_checked = -1.0
        self._has_setpoint_publisher = False
        self.counts = {
            diag.TICKS: 0,
            diag.REJECTED_STATES: 0,
            diag.REJECTED_SETPOINTS: 0,
            diag.SETPOINT_WAITS_TIMED_OUT: 0,
            diag.STACK_FALLBACKS: 0,
            diag.TORQUE_LIMITED: 0,
            diag.BARRIER_TICKS: 0,
            diag.BARRIER_ROWS_MAX: 0,
        }
        self.disturbance: np.ndarray | None = None
        self.levels_cut: list[str] = []  # the levels the torque limits cut last, with scales
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        # timeouts only (setpoints wake a waiting state themselves): no need to poll fast
        self.create_timer(0.01, self._watch, clock=wall)
        self.create_timer(1.0, self._publish_diagnostics, clock=wall)
        self.get_logger().info(f"task stack: {' > '.join(self.controller.stack.names)}")

    # ---------------------------------------------------------------- parameters
    def _on_params(self, changes: dict) -> None:
        node_opts = {k: v for k, v in changes.items() if k in OPTION_NAMES}
        core = {k: v for k, v in changes.items() if k not in OPTION_NAMES}
        before = self.controller.stack.names
        if core:
            self.controller.reconfigure(core)  # ConfigError (a ValueError) rejects it all
        self.opts.update(node_opts)
        if "setpoint_timeout" in node_opts:
            self.setpoints.timeout = node_opts["setpoint_timeout"]
        if self.controller.stack.names != before:
            self.get_logger().info(f"task stack: {' > '.join(self.controller.stack.names)}")
        self._stack_changed()

    def _stack_changed(self) -> None:
        """The task-error message of the current stack (its labels change with it)."""
        stack = self.controller.stack
        self.errors_out = TaskErrorsFiller([(t.name, t.coordinates) for t in stack.tasks])

    # ------------------------------------------------------------------ inputs
    def _on_state_bytes(self, data: bytes) -> None:
        try:
            msg = read_joint_state(data, names.JOINT_STATES)
        except MessageError as exc:
            self._reject(diag.REJECTED_STATES, str(exc))
            return
        self._on_state(msg)

    def _on_setpoint_bytes(self, data: bytes) -> None:
        try:
            msg = read_joint_trajectory(data, names.SETPOINT)
        except MessageError as exc:
            self._reject(diag.REJECTED_SETPOINTS, str(exc))
            return
        self._on_setpoint(msg)

    def _on_state(self, msg) -> None:
        """A state (a JointState or its :mod:`arm_msgs_py.cdr` view)."""
        try:
            t, q, qd, _ = parse_joint_state(msg, self.joint_names)
        except MessageError as exc:
            self._reject(diag.REJECTED_STATES, str(exc))
            return
        stamp_ns = time_to_ns(msg.header.stamp)
        if stamp_ns <= self.last_state_ns:
            self._reject(
                diag.REJECTED_STATES,
                f"{names.JOINT_STATES}: stamp {t:.9f} s is not after the last state",
            )
            return
        now_ns = self.get_clock().now().nanoseconds  # sim time (/clock) with use_sim_time
        if stamp_ns > now_ns + FUTURE_TOLERANCE_NS:
            self._reject(
                diag.REJECTED_STATES,
                f"{names.JOINT_STATES}: stamp {t:.9f} s is from the future (clock at {now_ns / 1e9:.9f} s)",
            )
            return
        self.last_state_ns = stamp_ns
        self.last_state_wall = time.monotonic()
        if self.simulator_lost:
            self.simulator_lost = False
            self.get_logger().info("states are back: commanding again")
        if self.pending is not None:  # a newer state replaces one still waiting
            self._process(use_latest=True)
        self.pending = (stamp_ns, t, q, qd, time.monotonic())
        self._process()

    def _on_setpoint(self, msg) -> None:
        """A setpoint (a JointTrajectory or its :mod:`arm_msgs_py.cdr` view)."""
        try:
            stamp_ns, sp = parse_setpoint(msg, self.known)
        except MessageError as exc:
            self._reject(diag.REJECTED_SETPOINTS, str(exc))
            return
        if self.setpoints.add(stamp_ns, sp):
            self.get_logger().info("setpoints are back")
        if self.pending is not None and self.pending[0] == stamp_ns:
            self._process()

    def _reject(self, counter: str, reason: str) -> None:
        self.counts[counter] += 1
        self.reject_log(reason)

    # ------------------------------------------------------------------ control
    def _waiting_for_setpoint(self) -> bool:
        if self.opts["require_setpoint"]:
            return True
        now = time.monotonic()
        if now - self._publishers_checked > 0.1:  # a graph query: not on every tick
            self._publishers_checked = now
            self._has_setpoint_publisher = self.setpoint_sub.get_publisher_count() > 0
        return self._has_setpoint_publisher

    def _process(self, use_latest: bool = False) -> None:
        stamp_ns, t, q, qd, arrived = self.pending
        found = self.setpoints.lookup(
            stamp_ns,
            time.monotonic() - arrived,
            expected=self._waiting_for_setpoint(),
            give_up=use_latest,
        )
        if found.wait:
            return  # the watch timer or the setpoint itself resumes
        if found.timed_out:
            self.counts[diag.SETPOINT_WAITS_TIMED_OUT] += 1
            self.get_logger().warning(
                f"no setpoint for t = {t:.6f} s within {self.setpoints.timeout:g} s: "
                "holding the last one at rest (or the measured pose) until setpoints come again"
            )
        self.pending = None
        out = self.controller.update(t, q, qd, found.reference)  # finite: see update
        # the command first: the simulator waits for it; the rest is off the loop
        self.pub_cmd.publish(self.command_out.fill(stamp_ns, effort=out.tau))
        ticks = self.counts[diag.TICKS]
        self.counts[diag.TICKS] = ticks + 1
        scales = out.level_scales
        if scales is not None and scales.min() < 1.0:  # the limits cut the lowest levels
            self.counts[diag.TORQUE_LIMITED] += 1
            names_ = self.controller.stack.names
            self.levels_cut = [
                f"{names_[k]}:{scales[k]:.3f}" for k in range(len(names_)) if scales[k] < 1.0
            ]
        if out.fallback is not None:
            self.counts[diag.STACK_FALLBACKS] += 1
            self.reject_log(
                f"t = {t:.6f} s: the stack cannot be evaluated ({out.fallback}): "
                "commanded the fallback torque g(q) - D qd"
            )
            return
        self.disturbance = out.disturbance
        columns = out.result.columns()
        stack = self.controller.stack
        if stack.has_barriers:
            active = int(round(float(columns[1].sum()))) - stack.equality_rows
            if active > 0:
                self.counts[diag.BARRIER_TICKS] += 1
                if active > self.counts[diag.BARRIER_ROWS_MAX]:
                    self.counts[diag.BARRIER_ROWS_MAX] = active
        if ticks % self.opts["task_errors_every"] == 0 and self.pub_err.get_subscription_count():
            self.pub_err.publish(self.errors_out.fill(stamp_ns, *columns))

    def _listen_to_states(self) -> None:
        depth = int(self.opts["state_queue_depth"])
        qos = LATEST_QOS if depth == 1 else profile(QosSpec("keep_last", depth))
        self.state_sub = self.create_subscription(
            JointState, names.JOINT_STATES, self._on_state_bytes, qos, raw=True
        )

    def _watch(self) -> None:
        if self.state_sub is None and self.setpoint_sub.get_publisher_count() > 0:
            self.get_logger().info("setpoint publisher found: listening to states")
            self._listen_to_states()
        if self.pending is not None:
            self._process()
        if (
            self.last_state_wall is not None
            and not self.simulator_lost
            and time.monotonic() - self.last_state_wall > self.opts["state_timeout"]
        ):
            self.simulator_lost = True
            self.get_logger().error(
                f"no state for {self.opts['state_timeout']:g} s: simulator lost, not commanding until it is back"
            )

    def _publish_diagnostics(self) -> None:
        lost = self.simulator_lost
        self.pub_diag.publish(
            diagnostics_msg(
                self.last_state_ns / 1e9 if self.last_state_ns >= 0 else 0.0,
                self.get_name(),
                diag.ERROR if lost else diag.OK,
                diag.SIMULATOR_LOST if lost else " > ".join(self.controller.stack.names),
                {
                    **self.counts,
                    diag.LEVELS_CUT: " ".join(self.levels_cut) or "none",
                    diag.DISTURBANCE: "off"
                    if self.disturbance is None
                    else " ".join(f"{v:.4f}" for v in self.disturbance),
                },
            )
        )


def main(args=None) -> int:
    return run_nodes([ControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
