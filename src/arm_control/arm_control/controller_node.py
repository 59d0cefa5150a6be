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
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from arm_control.config import CONTROLLER_NODE_OPTIONS, CONTROLLER_PARAMS
from arm_control.controller import Controller
from arm_msgs_py import names
from arm_msgs_py.convert import (
    MessageError,
    command_msg,
    parse_joint_state,
    parse_setpoint,
    seconds_to_time,
    task_errors_msg,
    time_to_ns,
)
from arm_msgs_py.params import declare_specs
from arm_msgs_py.qos import CONTROL_QOS, LATEST_QOS, VIEW_QOS
from arm_msgs_py.spin import RejectLog, run_nodes

__all__ = ["ControllerNode", "main"]

# a state may arrive a little before the /clock message of its own time
FUTURE_TOLERANCE_NS = 100_000_000


class ControllerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        self.reject_log = RejectLog(self.get_logger())
        values = declare_specs(
            self, (*CONTROLLER_PARAMS, *CONTROLLER_NODE_OPTIONS), self._on_params
        )
        self.opts = {s.name: values[s.name] for s in CONTROLLER_NODE_OPTIONS}
        core = {k: v for k, v in values.items() if k not in self.opts}
        self.controller = Controller.from_params(core)
        self.joint_names = names.joint_names(self.controller.arm.n)
        self.known = names.coordinate_names(self.controller.arm.n)
        self.pub_cmd = self.create_publisher(JointState, names.COMMANDS, CONTROL_QOS)
        self.pub_err = self.create_publisher(JointState, names.TASK_ERRORS, CONTROL_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, VIEW_QOS)
        self.setpoint_sub = self.create_subscription(
            JointTrajectory, names.SETPOINT, self._on_setpoint, CONTROL_QOS
        )
        # the newest state only: in lockstep one is in flight anyway, and in real-time mode a
        # controller that falls behind answers the newest state instead of a backlog.  With
        # require_setpoint it listens to states only once a setpoint publisher is there, so a
        # simulator that waits for its subscribers never starts before setpoints can flow.
        self.state_sub = None
        if not self.opts["require_setpoint"]:
            self._listen_to_states()
        self.setpoints: dict[int, dict] = {}  # stamp [ns] -> setpoint
        self.setpoints_absent = False  # a wait timed out: do not wait again until one comes
        self.pending = None  # (stamp_ns, t, q, qd, wall time it arrived)
        self.last_state_ns = -1
        self.last_state_wall: float | None = None
        self.simulator_lost = False
        self._publishers_checked = -1.0
        self._has_setpoint_publisher = False
        self.counts = {
            "ticks": 0,
            "rejected_states": 0,
            "rejected_setpoints": 0,
            "setpoint_waits_timed_out": 0,
        }
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.002, self._watch, clock=wall)
        self.create_timer(1.0, self._publish_diagnostics, clock=wall)
        self.get_logger().info(f"task stack: {' > '.join(self.controller.stack.names)}")

    # ---------------------------------------------------------------- parameters
    def _on_params(self, changes: dict) -> None:
        node_opts = {k: v for k, v in changes.items() if k in self.opts}
        core = {k: v for k, v in changes.items() if k not in self.opts}
        before = self.controller.stack.names
        if core:
            self.controller.reconfigure(core)  # ConfigError (a ValueError) rejects it all
        self.opts.update(node_opts)
        if self.controller.stack.names != before:
            self.get_logger().info(f"task stack: {' > '.join(self.controller.stack.names)}")

    # ------------------------------------------------------------------ inputs
    def _on_state(self, msg: JointState) -> None:
        try:
            t, q, qd, _ = parse_joint_state(msg, self.joint_names)
        except MessageError as exc:
            self._reject("rejected_states", str(exc))
            return
        stamp_ns = time_to_ns(msg.header.stamp)
        if stamp_ns <= self.last_state_ns:
            self._reject(
                "rejected_states",
                f"{names.JOINT_STATES}: stamp {t:.9f} s is not after the last state",
            )
            return
        now_ns = self.get_clock().now().nanoseconds  # sim time (/clock) with use_sim_time
        if stamp_ns > now_ns + FUTURE_TOLERANCE_NS:
            self._reject(
                "rejected_states",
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

    def _on_setpoint(self, msg: JointTrajectory) -> None:
        try:
            stamp_ns, sp = parse_setpoint(msg, self.known)
        except MessageError as exc:
            self._reject("rejected_setpoints", str(exc))
            return
        self.setpoints[stamp_ns] = sp
        if self.setpoints_absent:
            self.setpoints_absent = False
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
        used = stamp_ns if stamp_ns in self.setpoints else None
        if used is None:
            if not use_latest and not self.setpoints_absent and self._waiting_for_setpoint():
                if time.monotonic() - arrived < self.opts["setpoint_timeout"]:
                    return  # the watch timer or the setpoint itself resumes
                self.counts["setpoint_waits_timed_out"] += 1
                self.setpoints_absent = True  # stop waiting until setpoints come again
                self.get_logger().warning(
                    f"no setpoint for t = {t:.6f} s within {self.opts['setpoint_timeout']:g} s: "
                    "holding the last one (or the measured pose) until setpoints come again"
                )
            # hold the latest setpoint at or before this state (none: the tasks hold the pose)
            older = [k for k in self.setpoints if k <= stamp_ns]
            used = max(older) if older else None
        sp = self.setpoints.get(used) if used is not None else None
        if sp is not None and used != stamp_ns:  # a stale setpoint: hold its position, at rest
            sp = {c: (p, 0.0, 0.0) for c, (p, _, _) in sp.items()}
        self.pending = None
        out = self.controller.update(t, q, qd, sp)
        if not np.all(np.isfinite(out.tau)):
            self.get_logger().error(
                f"non-finite torque {out.tau.tolist()} at t = {t:.6f} s: not sent"
            )
            return
        self.pub_cmd.publish(command_msg(t, self.joint_names, out.tau))
        if self.pub_err.get_subscription_count():
            self.pub_err.publish(task_errors_msg(t, out.result.levels))
        self.counts["ticks"] += 1
        if used is not None:  # forget what is older than the setpoint used (keep it for holding)
            for k in [k for k in self.setpoints if k < used]:
                del self.setpoints[k]

    def _listen_to_states(self) -> None:
        self.state_sub = self.create_subscription(
            JointState, names.JOINT_STATES, self._on_state, LATEST_QOS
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
        status = DiagnosticStatus(
            level=DiagnosticStatus.ERROR if self.simulator_lost else DiagnosticStatus.OK,
            name=f"arm/{self.get_name()}",
            message="simulator lost"
            if self.simulator_lost
            else " > ".join(self.controller.stack.names),
            hardware_id="controller",
            values=[KeyValue(key=k, value=str(v)) for k, v in self.counts.items()],
        )
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = seconds_to_time(
            self.last_state_ns / 1e9 if self.last_state_ns >= 0 else 0.0
        )
        self.pub_diag.publish(arr)


def main(args=None) -> int:
    return run_nodes([ControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
