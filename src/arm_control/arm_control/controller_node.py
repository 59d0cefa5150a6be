"""The controller node: task-stack torques for every state, switchable at runtime.

For each /joint_states message (time t_k) it takes the setpoint stamped t_k
(the trajectory node sends it `lookahead` periods ahead, 20 by default, so it is usually there first;
otherwise it waits, up to ``setpoint_timeout`` of wall time or, with
``setpoint_wait: while_published`` (lockstep), as long as a setpoint publisher is
there, then holds the latest one) and publishes /arm/joint_commands stamped t_k.  The stack and every
gain change with ``ros2 param set``: a bad value is rejected with its reason
and the running stack is untouched; a good one takes effect on the next tick.

The node is built with its state path (:mod:`arm_control.state_paths`): states
over /joint_states (the default), or handed over in the simulator's tick
(``bringup --composed``, :mod:`arm_control.composition`).  Either way it owns its
parameters (checked and built on the executor thread, swapped in under the
loop's lock between two ticks) and publishes the commands, task errors and
diagnostics.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from arm_control.controller_params import CONTROLLER, OPTION_NAMES, apply_options
from arm_control.state_paths import DdsStates, StatePath
from arm_msgs_py import diagnostics as diag
from arm_msgs_py import names
from arm_msgs_py.cdr import read_joint_trajectory
from arm_msgs_py.convert import JointStateFiller, TaskErrorsFiller, diagnostics_msg
from arm_msgs_py.parse import MessageError, parse_setpoint
from arm_msgs_py.ros_params import ConfigurationPublisher, declare_specs
from arm_msgs_py.ros_qos import CONTROL_QOS, VIEW_QOS
from arm_msgs_py.sources import new_graph_id
from arm_msgs_py.spin import RejectLog, run_nodes
from arm_msgs_py.unlocked import loop_publisher
from arm_sim.registry import all_parameter_names

__all__ = ["ControllerNode", "main"]


class ControllerNode(Node):
    """The ROS adapter of :class:`~arm_control.control_loop.ControlLoop`: states and
    setpoints in, the loop's calls, commands (and task errors, diagnostics) out."""

    def __init__(self, path: StatePath | None = None, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        self.path = DdsStates() if path is None else path
        if self.path.clock_from_loop and self.get_parameter("use_sim_time").value:
            # the simulator in this process is the clock; the loop hands over each state
            # with its stamp, so the node need not wake up for every /clock
            self.set_parameters([Parameter("use_sim_time", value=False)])
        self.reject_log = RejectLog(self.get_logger())
        values = declare_specs(self, CONTROLLER.specs, self._on_params, all_parameter_names)
        setup = CONTROLLER.validate(values)
        self.controller, self.opts = setup.controller, setup.options
        # the thread that answers the states: the executor's (run_nodes applies it), unless
        # the loop runs on the simulator's stepping thread
        self.executor_priority = self.path.executor_priority(self.opts.realtime_priority)
        self.controller.warm_up()  # compiled before the first state, not on it
        self.joint_names = self.controller.arm.joint_names  # of /joint_states
        self.known = self.controller.arm.setpoint_coordinates
        # the loop's topics: written with the interpreter lock released (arm_msgs_py.unlocked)
        self.pub_cmd = loop_publisher(self, JointState, names.COMMANDS)
        self.command_out = JointStateFiller(self.joint_names, ("effort",))
        self.instance = new_graph_id()  # this controller, among those of its graph
        self.graph_known(self.opts.graph_id)
        self._stack_changed()
        self.pub_err = loop_publisher(self, JointState, names.TASK_ERRORS)
        self.pub_diag = self.create_publisher(
            DiagnosticArray, names.local(names.DIAGNOSTICS), VIEW_QOS
        )
        # both inputs are read raw and decoded by arm_msgs_py.cdr: no rclpy message is built
        self.setpoint_sub = self.create_subscription(
            JointTrajectory,
            names.local(names.SETPOINT),
            self._on_setpoint_bytes,
            CONTROL_QOS,
            raw=True,
        )
        self._publishers_checked = -1.0
        self._has_setpoint_publisher = False
        self.loop = setup.loop(self, expected=self._setpoints_expected)
        self.path.open(self)
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        # timeouts only (setpoints wake a waiting state themselves): no need to poll fast
        self.create_timer(0.01, self._watch, clock=wall)
        self.create_timer(1.0, self._publish_diagnostics, clock=wall)
        self.get_logger().info(f"task stack: {' > '.join(self.controller.stack.names)}")
        # what runs, for every bag: now and after each change
        self.config_out = ConfigurationPublisher(
            self, values, self._now_ns, graph=self.opts.graph_id
        )
        self.config_out.publish()

    def _now_ns(self) -> int:
        return self.path.now_ns()

    def setpoints_ready(self) -> bool:
        """The setpoints can come (when they are required): the loop may start."""
        return not self.opts.require_setpoint or self.setpoint_sub.get_publisher_count() > 0

    # ---------------------------------------------------------------- parameters
    def _on_params(self, changes: dict) -> None:
        node_opts = {k: v for k, v in changes.items() if k in OPTION_NAMES}
        core = {k: v for k, v in changes.items() if k not in OPTION_NAMES}
        before = self.controller.stack.names
        # checked and built here (ConfigError, a ValueError, rejects it all), swapped in
        # under the loop's lock: never halfway through a tick
        prepared = self.controller.prepare(core) if core else None
        with self.path.lock():
            if prepared is not None:
                self.controller.commit(prepared)
            if node_opts:
                self.opts = apply_options(getattr(self, "loop", None), self.opts, node_opts)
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
            and tick % self.opts.task_errors_every == 0
            and self.pub_err.get_subscription_count()
        )
        self.path.command(stamp_ns, out.tau, out.result.columns() if errors else None)

    def resend(self, stamp_ns: int, tau) -> None:
        self.path.command(stamp_ns, tau, None)

    def publish(self, stamp_ns: int, tau, columns, errors_out) -> None:
        """The command first (the simulator waits for it), then the task errors."""
        self.pub_cmd.publish(self.command_out.fill(stamp_ns, effort=tau))
        if columns is not None:
            self.pub_err.publish(errors_out.fill(stamp_ns, *columns))

    def graph_known(self, graph: str) -> None:
        """The graph this controller serves: named in every command it sends (the
        simulator takes no other graph's)."""
        sender = f"{graph}/{self.instance}"
        if graph and self.command_out.msg.header.frame_id != sender:
            self.command_out.msg.header.frame_id = sender
            self.get_logger().info(f"serving graph {graph} (as {sender})")

    def log(self, level: str, message: str, every_tick: bool = False) -> None:
        self.path.log(level, message, every_tick)

    # ------------------------------------------------------------------ inputs
    def _on_setpoint_bytes(self, data: bytes) -> None:
        try:
            msg = read_joint_trajectory(data, names.SETPOINT)
            stamp_ns, sp = parse_setpoint(msg, self.known)
        except MessageError as exc:
            with self.path.lock():
                reason = self.loop.reject(diag.REJECTED_SETPOINTS, str(exc))
            self.reject_log(reason)
            return
        self.path.setpoint(stamp_ns, sp)

    def _setpoints_expected(self) -> bool:
        # required, a timed wait waits even before a publisher is seen; a wait while
        # published follows the publisher alone (DDS's liveliness: gone when it dies)
        if self.opts.require_setpoint and self.opts.setpoint_wait == "timeout":
            return True
        now = time.monotonic()
        if now - self._publishers_checked > 0.1:  # a graph query: not on every tick
            self._publishers_checked = now
            self._has_setpoint_publisher = self.setpoint_sub.get_publisher_count() > 0
        return self._has_setpoint_publisher

    def _watch(self) -> None:
        self.path.watch()

    def _publish_diagnostics(self) -> None:
        loop = self.loop
        with self.path.lock():  # one consistent snapshot of the loop
            lost = loop.simulator_lost
            refusing = self.path.fault_reason
            message = diag.SIMULATOR_LOST if lost else " > ".join(self.controller.stack.names)
            t = loop.last_state_ns / 1e9 if loop.last_state_ns >= 0 else 0.0
            values = {
                **loop.counts,
                **self.path.diagnostics(),
                diag.LEVELS_CUT: " ".join(loop.levels_cut) or "none",
                diag.DISTURBANCE: "off"
                if loop.disturbance is None
                else " ".join(f"{v:.4f}" for v in loop.disturbance),
            }
        self.pub_diag.publish(
            diagnostics_msg(
                t,
                self.get_name(),
                diag.ERROR if lost or refusing is not None else diag.OK,
                refusing if refusing is not None else message,
                values,
            )
        )


def main(args=None) -> int:
    return run_nodes([ControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
