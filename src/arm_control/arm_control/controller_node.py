"""The controller node: task-stack torques for every state, switchable at runtime.

For each /joint_states message (time t_k) it takes the setpoint stamped t_k
(the trajectory node sends it one period ahead, so it is usually there first;
otherwise it waits up to ``setpoint_timeout`` of wall time, then holds the
latest one) and publishes /arm/joint_commands stamped t_k.  The stack and every
gain change with ``ros2 param set``: a bad value is rejected with its reason
and the running stack is untouched; a good one takes effect on the next tick.

Composed (``bringup --composed``, :meth:`ControllerNode.attach`): the node lives in
the simulator's process and its loop runs in the simulator's
(:class:`arm_control.composed.ComposedLoop`): it hears no /joint_states, the loop
hands it each state; it still owns its parameters (checked and built on the
executor thread, swapped in under the loop's lock between two ticks) and still
publishes the commands, task errors and diagnostics, in real time through the
simulator's publishing thread.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from arm_control.node_params import CONTROLLER, OPTION_NAMES
from arm_msgs_py import diagnostics as diag
from arm_msgs_py import names
from arm_msgs_py.cdr import read_joint_state, read_joint_trajectory
from arm_msgs_py.convert import JointStateFiller, TaskErrorsFiller, diagnostics_msg
from arm_msgs_py.parse import MessageError, parse_joint_state, parse_setpoint, time_to_ns
from arm_msgs_py.qos import QosSpec
from arm_msgs_py.ros_params import ConfigurationPublisher, declare_specs
from arm_msgs_py.ros_qos import CONTROL_QOS, LATEST_QOS, TOPIC_QOS, VIEW_QOS, profile
from arm_msgs_py.sources import SinglePublisher
from arm_msgs_py.spin import RejectLog, log_at, run_nodes
from arm_sim.registry import all_parameter_names

__all__ = ["ControllerNode", "main"]


class ControllerNode(Node):
    """The ROS adapter of :class:`~arm_control.control_loop.ControlLoop`: states and
    setpoints in, the loop's calls, commands (and task errors, diagnostics) out."""

    def __init__(self, composed: bool = False, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        self.composed = None  # the ComposedLoop, once attached
        self.is_composed = bool(composed)
        self.handoff = None  # composed real time: the simulator's publishing thread
        self._lock = contextlib.nullcontext()  # composed: the loop's lock
        if composed and self.get_parameter("use_sim_time").value:
            # the simulator in this process is the clock; the loop hands over each state
            # with its stamp, so the node need not wake up for every /clock
            self.set_parameters([Parameter("use_sim_time", value=False)])
        self.reject_log = RejectLog(self.get_logger())
        values = declare_specs(self, CONTROLLER.specs, self._on_params, all_parameter_names)
        setup = CONTROLLER.validate(values)
        self.controller, self.opts = setup.controller, setup.options
        # the thread that answers the states: the executor's (run_nodes applies it); composed,
        # the loop runs on the simulator's stepping thread instead
        self.executor_priority = 0 if composed else int(self.opts["realtime_priority"])
        self.controller.warm_up()  # compiled before the first state, not on it
        self.joint_names = names.joint_names(self.controller.arm.n)
        self.known = names.coordinate_names(self.controller.arm.n)
        self.pub_cmd = self.create_publisher(JointState, names.COMMANDS, TOPIC_QOS[names.COMMANDS])
        self.command_out = JointStateFiller(self.joint_names, ("effort",))
        self._stack_changed()
        self.pub_err = self.create_publisher(
            JointState, names.TASK_ERRORS, TOPIC_QOS[names.TASK_ERRORS]
        )
        self.pub_diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, VIEW_QOS)
        # both inputs are read raw and decoded by arm_msgs_py.cdr: no rclpy message is built
        self.setpoint_sub = self.create_subscription(
            JointTrajectory, names.SETPOINT, self._on_setpoint_bytes, CONTROL_QOS, raw=True
        )
        self._publishers_checked = -1.0
        self._has_setpoint_publisher = False
        self.loop = setup.loop(self, expected=self._setpoints_expected)
        # the newest state only: in lockstep one is in flight anyway, and in real-time mode a
        # controller that falls behind answers the newest state instead of a backlog.  It
        # listens to states only once its command publisher has matched a subscriber (the
        # simulator: matched on the writer's side, so the first command is delivered) and,
        # with require_setpoint, a setpoint publisher is there: a simulator that waits for
        # its subscribers never starts before commands and setpoints can flow.
        self.state_sub = None
        self.simulators = SinglePublisher(names.JOINT_STATES, "the simulator")
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        # timeouts only (setpoints wake a waiting state themselves): no need to poll fast
        self.create_timer(0.01, self._watch, clock=wall)
        self.create_timer(1.0, self._publish_diagnostics, clock=wall)
        self.get_logger().info(f"task stack: {' > '.join(self.controller.stack.names)}")
        # what runs, for every bag: now and after each change
        self.config_out = ConfigurationPublisher(self, values, self._now_ns)
        self.config_out.publish()

    def attach(self, composed, handoff=None) -> None:
        """Composed mode: states come from ``composed`` (an
        :class:`arm_control.composed.ComposedLoop` around this node's loop), answers go
        back to it; ``handoff``: the publishing thread for the topics (real time)."""
        if not self.is_composed:
            raise RuntimeError("attach: this controller was not built composed")
        self.composed = composed
        self.handoff = handoff
        self._lock = composed.locked()

    def _now_ns(self) -> int:
        """Sim time: the simulator's own when composed (this node then follows no /clock),
        else this node's clock (/clock with use_sim_time)."""
        if self.is_composed:  # sim time 0 until the loop is attached
            return self.composed.core.stamp_ns if self.composed is not None else 0
        return self.get_clock().now().nanoseconds

    def ready_for_states(self) -> bool:
        """Composed: the simulator may start (the setpoints can come, when required)."""
        return not self.opts["require_setpoint"] or self.setpoint_sub.get_publisher_count() > 0

    # ---------------------------------------------------------------- parameters
    def _on_params(self, changes: dict) -> None:
        node_opts = {k: v for k, v in changes.items() if k in OPTION_NAMES}
        core = {k: v for k, v in changes.items() if k not in OPTION_NAMES}
        before = self.controller.stack.names
        # checked and built here (ConfigError, a ValueError, rejects it all), swapped in
        # under the loop's lock: never halfway through a tick
        prepared = self.controller.prepare(core) if core else None
        with self._lock:
            if prepared is not None:
                self.controller.commit(prepared)
            self.opts.update(node_opts)
            if hasattr(self, "loop"):
                if "setpoint_timeout" in node_opts:
                    self.loop.setpoints.timeout = node_opts["setpoint_timeout"]
                if "state_timeout" in node_opts:
                    self.loop.state_timeout = node_opts["state_timeout"]
            self._stack_changed()  # the labels of the stack the next tick runs
        if self.controller.stack.names != before:
            self.get_logger().info(f"task stack: {' > '.join(self.controller.stack.names)}")
        if hasattr(self, "config_out"):
            self.config_out.publish(changes)

    def _stack_changed(self) -> None:
        """The task-error message of the current stack (its labels change with it)."""
        stack = self.controller.stack
        self.errors_out = TaskErrorsFiller([(t.name, t.coordinates) for t in stack.tasks])

    # ------------------------------------------------------------- loop outputs
    def command(self, stamp_ns: int, out, tick: int) -> None:
        errors = (
            out.result is not None
            and tick % self.opts["task_errors_every"] == 0
            and self.pub_err.get_subscription_count()
        )
        if self.composed is not None:
            self.composed.command(stamp_ns, out.tau)  # to the simulator, in this tick
            if self.handoff is not None:  # real time: the topics off the stepping thread
                columns = tuple(np.array(c) for c in out.result.columns()) if errors else None
                self.handoff.defer(self._publish, stamp_ns, out.tau, columns, self.errors_out)
                return
        # the command first: the simulator waits for it; the rest is off the loop
        self._publish(stamp_ns, out.tau, out.result.columns() if errors else None, self.errors_out)

    def _publish(self, stamp_ns: int, tau, columns, errors_out) -> None:
        self.pub_cmd.publish(self.command_out.fill(stamp_ns, effort=tau))
        if columns is not None:
            self.pub_err.publish(errors_out.fill(stamp_ns, *columns))

    def log(self, level: str, message: str, every_tick: bool = False) -> None:
        if every_tick:
            self.reject_log(message)  # throttled by kind
        else:
            log_at(self.get_logger(), level, message)

    # ------------------------------------------------------------------ inputs
    def _on_state_bytes(self, data: bytes) -> None:
        loop = self.loop
        if self.simulators.mixed:  # two graphs on one domain: never mixed
            self.reject_log(loop.reject(diag.REJECTED_STATES, self.simulators.reason))
            return
        try:
            msg = read_joint_state(data, names.JOINT_STATES)
            _, q, qd, _ = parse_joint_state(msg, self.joint_names)
        except MessageError as exc:
            self.reject_log(loop.reject(diag.REJECTED_STATES, str(exc)))
            return
        stamp_ns = time_to_ns(msg.header.stamp)
        now_ns = self.get_clock().now().nanoseconds  # sim time (/clock) with use_sim_time
        reason = loop.state(stamp_ns, q, qd, now_ns)
        if reason is not None:
            self.reject_log(f"{names.JOINT_STATES}: {reason}")

    def _on_setpoint_bytes(self, data: bytes) -> None:
        try:
            msg = read_joint_trajectory(data, names.SETPOINT)
            stamp_ns, sp = parse_setpoint(msg, self.known)
        except MessageError as exc:
            with self._lock:
                self.reject_log(self.loop.reject(diag.REJECTED_SETPOINTS, str(exc)))
            return
        if self.composed is not None:
            self.composed.setpoint(stamp_ns, sp)  # a state waiting for it goes on now
        else:
            self.loop.setpoint(stamp_ns, sp)

    def _setpoints_expected(self) -> bool:
        if self.opts["require_setpoint"]:
            return True
        now = time.monotonic()
        if now - self._publishers_checked > 0.1:  # a graph query: not on every tick
            self._publishers_checked = now
            self._has_setpoint_publisher = self.setpoint_sub.get_publisher_count() > 0
        return self._has_setpoint_publisher

    def _listen_to_states(self) -> None:
        depth = int(self.opts["state_queue_depth"])
        qos = LATEST_QOS if depth == 1 else profile(QosSpec("keep_last", depth))
        self.state_sub = self.create_subscription(
            JointState, names.JOINT_STATES, self._on_state_bytes, qos, raw=True
        )

    def _watch(self) -> None:
        if self.is_composed:
            if self.composed is not None:
                self.composed.loop_watch()
            return
        if self.state_sub is not None:
            line = self.simulators.update(self.state_sub.get_publisher_count())
            if line is not None:
                if self.simulators.mixed:  # one call site per severity (rclpy requires it)
                    self.get_logger().error(line)
                else:
                    self.get_logger().info(line)
        if self.state_sub is None and self._ready_to_answer():
            self.get_logger().info("command subscriber matched: listening to states")
            self._listen_to_states()
        self.loop.watch()

    def _ready_to_answer(self) -> bool:
        if self.pub_cmd.get_subscription_count() == 0:
            return False
        return not self.opts["require_setpoint"] or self.setpoint_sub.get_publisher_count() > 0

    def _publish_diagnostics(self) -> None:
        loop = self.loop
        with self._lock:  # one consistent snapshot of the loop
            lost = loop.simulator_lost
            mixed = self.simulators.mixed
            message = diag.SIMULATOR_LOST if lost else " > ".join(self.controller.stack.names)
            t = loop.last_state_ns / 1e9 if loop.last_state_ns >= 0 else 0.0
            values = {
                **loop.counts,
                diag.STATE_PUBLISHERS: self.simulators.publishers,
                diag.LOOP: "composed" if self.is_composed else "separate",
                diag.LEVELS_CUT: " ".join(loop.levels_cut) or "none",
                diag.DISTURBANCE: "off"
                if loop.disturbance is None
                else " ".join(f"{v:.4f}" for v in loop.disturbance),
            }
        self.pub_diag.publish(
            diagnostics_msg(
                t,
                self.get_name(),
                diag.ERROR if lost or mixed else diag.OK,
                self.simulators.reason if mixed else message,
                values,
            )
        )


def main(args=None) -> int:
    return run_nodes([ControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
