"""The simulator node: integrates the arm and publishes clock, state, markers and pose.

Lockstep (default): publish the state for t_k, wait for the command stamped
t_k, integrate one control period with it, repeat: deterministic, as fast as
the graph allows.  It starts once ``wait_for_subscribers`` nodes listen to
/joint_states and a command publisher exists.  Real-time mode: a wall timer
steps every control period with the latest command held.

A command that does not come within ``command_timeout`` (wall time) is a
fault: the simulator applies the safe torque ``tau = g(q) - D qd`` (gravity
compensation plus joint damping, from its own model) and steps on in real time
until a controller answers again; it says so in the log and on /diagnostics.
A command that cannot be used (NaN, wrong names or length, wrong stamp) is
rejected with the reason and counted; nothing non-finite is ever integrated.

Joint-state ``effort`` is the torque actually applied over the period that
ended at the state's stamp (after actuator saturation).
"""

from __future__ import annotations

import sys
import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from arm_msgs_py import diagnostics as diag
from arm_msgs_py import names
from arm_msgs_py.cdr import read_joint_state
from arm_msgs_py.convert import (
    ClockFiller,
    JointStateFiller,
    MarkersFiller,
    PoseFiller,
    diagnostics_msg,
)
from arm_msgs_py.parse import MessageError, parse_command
from arm_msgs_py.ros_params import declare_specs
from arm_msgs_py.ros_qos import CLOCK_QOS, CONTROL_QOS, VIEW_QOS
from arm_msgs_py.spin import RejectLog, run_nodes
from arm_sim.deadline import DeadlineLoop
from arm_sim.node_params import SIMULATOR

__all__ = ["SimulatorNode", "main"]


class SimulatorNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("simulator", **kwargs)
        self.reject_log = RejectLog(self.get_logger())
        if self.get_parameter("use_sim_time").value:
            # the simulator is the clock: it stamps everything with its own time and
            # must not also follow (and wake up for) the /clock it publishes
            self.set_parameters([Parameter("use_sim_time", value=False)])
        self.p = declare_specs(self, SIMULATOR.specs, self._on_params)
        self.physics, q0, qd0, obstacles = SIMULATOR.validate(self.p)
        self.arm = self.physics.arm
        self.joint_names = names.joint_names(self.arm.n)
        self.physics.reset(q0, qd0)
        self.physics.warm_up()  # compiled before the first step, not on it
        # the per-tick messages, built once and filled in place
        self.state_out = JointStateFiller(self.joint_names)
        self.pose_out = PoseFiller()
        self.clock_out = ClockFiller()
        self.X = np.zeros(3)  # end-effector [theta, x, y] of the current state
        self.lockstep = self.p["mode"] == "lockstep"
        self.pub_clock = self.create_publisher(Clock, names.CLOCK, CLOCK_QOS)
        self.pub_state = self.create_publisher(JointState, names.JOINT_STATES, CONTROL_QOS)
        self.pub_pose = self.create_publisher(PoseStamped, names.EE_POSE, CONTROL_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, names.MARKERS, VIEW_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, VIEW_QOS)
        # read raw and decoded by arm_msgs_py.cdr: no rclpy message is built per command
        self.sub_cmd = self.create_subscription(
            JointState, names.COMMANDS, self._on_command_bytes, CONTROL_QOS, raw=True
        )
        self.started = False
        self.start_wall: float | None = None
        self.stop_wall: float | None = None
        self.ready_since: float | None = None
        self.stopped = False
        self.fault = False
        self.latest_tau = np.zeros(self.arm.n)
        self.rejected = 0
        self.stale = 0
        self.last_command_ns = -1
        self.faults = 0
        self.fault_ns = 0
        self.ticks = 0
        self.sent_wall: dict[int, float] = {}  # state stamp [ns] -> wall time it was published
        self.sent_order: deque[int] = deque()  # its keys, oldest first
        self.answered = 0  # states whose own command came back
        self.published = 0  # states published
        self.latencies: deque[float] = deque(maxlen=100_000)  # state -> its command [s]
        self.last_command_wall = time.monotonic()
        # the world is static: its markers are built once
        self.markers_out = MarkersFiller(
            obstacles.drawn_lines(), obstacles.band_lines(), self.p["path_length"]
        )
        # wall timers: start-up / fault watch, and the real-time or fault stepping
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)  # not /clock: we publish it
        self.watch = self.create_timer(0.01, self._watch, clock=wall)
        # real-time (and fault) stepping: its own thread, on absolute deadlines
        self.stepper = DeadlineLoop(
            self.physics.dt,
            self._realtime_step,
            "simulator-steps",
            priority=self.p["realtime_priority"] if not self.lockstep else 0,
            on_priority_error=self.get_logger().warning,
        )
        if not self.lockstep:
            # a thread waiting for the interpreter lock gets it within this [s]
            sys.setswitchinterval(min(sys.getswitchinterval(), 0.25 * self.physics.dt))
        self.diag_timer = self.create_timer(1.0, self._publish_diagnostics, clock=wall)
        self.get_logger().info(
            f"{self.arm.n}-link arm, dt {self.physics.dt * 1e3:g} ms x {self.physics.substeps} RK4, "
            f"mode {self.p['mode']}; waiting for {self.p['wait_for_subscribers']} subscriber(s) on {names.JOINT_STATES}"
        )

    # ---------------------------------------------------------------- parameters
    def _on_params(self, changes: dict) -> None:
        self.p.update(changes)  # the physics parameters are read-only; the rest apply at once

    # ------------------------------------------------------------------ stepping
    def _publish_state(self) -> None:
        ph = self.physics
        stamp_ns = self._state_ns()
        # the state first: it is what the controller waits for
        self.pub_state.publish(self.state_out.fill(stamp_ns, ph.q, ph.qd, ph.tau_applied))
        self.published += 1
        sent = self.sent_wall
        sent[stamp_ns] = time.monotonic()
        self.sent_order.append(stamp_ns)
        if len(self.sent_order) > 1000:
            sent.pop(self.sent_order.popleft(), None)
        p, ticks = self.p, self.ticks
        if ticks % p["clock_every"] == 0:
            self.pub_clock.publish(self.clock_out.fill(stamp_ns))
        X = self.X
        self.arm.end_effector(ph.q, X)
        if ticks % p["pose_every"] == 0 and self.pub_pose.get_subscription_count():
            self.pub_pose.publish(self.pose_out.fill(stamp_ns, X[0], X[1], X[2]))
        if ticks % p["marker_every"] == 0:
            self.markers_out.add_path_point(X[1], X[2])
            if self.pub_markers.get_subscription_count():
                self.pub_markers.publish(
                    self.markers_out.fill(stamp_ns, self.arm.joint_positions(ph.q))
                )

    def _step(self, tau) -> None:
        stop = self.p["stop_time"]
        if stop > 0.0 and self.physics.t >= stop - 0.5 * self.physics.dt:
            if not self.stopped:
                self.stopped = True
                self.stop_wall = time.monotonic()
                self.stepper.stop()
                self.get_logger().info(
                    f"stop_time {stop:g} s reached after {self.ticks} ticks: holding"
                )
                self._publish_diagnostics()
            return
        self.physics.advance(tau)
        self.ticks += 1
        self._publish_state()

    def _safe_torque(self) -> np.ndarray:
        ph = self.physics
        return self.arm.gravity_torques(ph.q) - self.p["safe_damping"] * ph.qd

    def _state_ns(self) -> int:
        return int(round(self.physics.t * 1e9))  # the state's stamp

    def _on_command_bytes(self, data: bytes) -> None:
        try:
            msg = read_joint_state(data, names.COMMANDS)
        except MessageError as exc:
            self._reject(str(exc))
            return
        self._on_command(msg)

    def _on_command(self, msg) -> None:
        """A command (a JointState or its :mod:`arm_msgs_py.cdr` view)."""
        try:
            stamp_ns, tau = parse_command(msg, self.joint_names)
        except MessageError as exc:
            self._reject(str(exc))
            return
        now_ns = self._state_ns()
        if stamp_ns > now_ns:
            self._reject(
                f"{names.COMMANDS}: stamp {stamp_ns} ns is ahead of the state ({now_ns} ns)"
            )
            return
        if stamp_ns < self.last_command_ns:
            self._reject(f"{names.COMMANDS}: stamp {stamp_ns} ns is older than the last command's")
            return
        sent = self.sent_wall.pop(stamp_ns, None)
        if sent is not None:
            self.latencies.append(time.monotonic() - sent)
            if stamp_ns == now_ns:
                self.answered += 1
        if self.fault and stamp_ns < self.fault_ns:
            self.stale += 1  # an answer from before the fault (a dead controller's, queued)
            return
        if self.lockstep and not self.fault and self.started and stamp_ns != now_ns:
            self.stale += 1  # an answer to an older state (after a fault): already handled
            return
        self.last_command_ns = stamp_ns
        self.last_command_wall = time.monotonic()
        self.latest_tau = tau
        if self.fault:
            self.fault = False
            self.get_logger().info("controller is back: commands resumed")
            if self.lockstep:
                self.stepper.stop()
                self._step(tau)
            return
        if self.lockstep and self.started:
            self._step(tau)

    def _reject(self, reason: str) -> None:
        self.rejected += 1
        self.reject_log(f"command: {reason}")

    def _watch(self) -> None:
        if self.stopped:  # keep the final time visible to late or lossy /clock subscribers
            self.pub_clock.publish(self.clock_out.fill(self._state_ns()))
            return
        if not self.started:
            subs = self.pub_state.get_subscription_count()
            ready = subs >= self.p["wait_for_subscribers"] and (
                not self.lockstep or self.sub_cmd.get_publisher_count() > 0
            )
            if not ready:
                self.ready_since = None
                return
            if self.ready_since is None:
                self.ready_since = time.monotonic()
            if time.monotonic() - self.ready_since >= self.p["start_delay"]:
                self.started = True
                self.start_wall = time.monotonic()
                self.last_command_wall = time.monotonic()
                self.get_logger().info(f"starting: {subs} subscriber(s) on {names.JOINT_STATES}")
                self._publish_state()
                if not self.lockstep:
                    self.stepper.start()
            return
        if self.ticks == 0 and self.last_command_ns < 0:
            # until the first command: repeat the initial pose, for a trajectory node whose
            # pose subscription matched after the first state went out (it starts from it)
            X = self.X
            self.arm.end_effector(self.physics.q, X)
            self.pub_pose.publish(self.pose_out.fill(self._state_ns(), X[0], X[1], X[2]))
        if (
            not self.stopped
            and not self.fault
            and time.monotonic() - self.last_command_wall > self.p["command_timeout"]
        ):
            self.fault = True
            self.fault_ns = self._state_ns()  # only an answer to this state or a later one ends it
            self.faults += 1
            self.get_logger().error(
                f"no command for {self.p['command_timeout']:g} s at t = {self.physics.t:.3f} s: "
                "applying the safe torque (gravity compensation + damping)"
            )
            if self.lockstep:
                self.stepper.start()

    def _realtime_step(self) -> None:
        """One step on the stepping thread: the latest command held, or the safe torque."""
        if not self.started:
            return
        if self.fault:
            tau = self._safe_torque()
        else:
            tau = self.latest_tau
            if time.monotonic() - self.last_command_wall > self.p["command_timeout"]:
                return  # the watch timer declares the fault
        self._step(tau)

    @property
    def late_ticks(self) -> int:
        """Real-time steps that started more than one period after their deadline."""
        return self.stepper.late

    def _latency(self, pct: float) -> float:
        """Percentile of the state-to-command latency [us] (wall time, this node's view)."""
        return (
            float(np.percentile(np.array(self.latencies), pct) * 1e6)
            if self.latencies
            else float("nan")
        )

    def destroy_node(self) -> None:
        self.stepper.close()  # no step (and no publish) after this
        self.get_logger().info(
            f"stopping after {self.ticks} ticks: {self._rate():.0f} ticks/s, late ticks {self.late_ticks}, "
            f"state-to-command latency p50 {self._latency(50):.0f} us, p99 {self._latency(99):.0f} us, "
            f"answered {100.0 * self._answered():.2f} %"
        )
        super().destroy_node()

    def _rate(self) -> float:
        """Ticks per wall second since the start (to the stop, once stopped)."""
        if self.start_wall is None:
            return 0.0
        end = self.stop_wall if self.stop_wall is not None else time.monotonic()
        return self.ticks / max(end - self.start_wall, 1e-9)

    def _publish_diagnostics(self) -> None:
        message = (
            diag.STOPPED
            if self.stopped
            else "no command: safe torque applied"
            if self.fault
            else "running"
            if self.started
            else "waiting"
        )
        values = {
            diag.SIM_TIME: f"{self.physics.t:.6f}",
            diag.TICKS: self.ticks,
            diag.TICKS_PER_S: f"{self._rate():.1f}",
            diag.LATE_TICKS: self.late_ticks,
            diag.MAX_LATENESS_US: f"{self.stepper.max_lateness * 1e6:.0f}",
            diag.LATENCY_P50_US: f"{self._latency(50):.0f}",
            diag.LATENCY_P99_US: f"{self._latency(99):.0f}",
            diag.REJECTED_COMMANDS: self.rejected,
            diag.STALE_COMMANDS: self.stale,
            diag.COMMAND_FAULTS: self.faults,
            diag.SATURATED: self.physics.saturated.tolist(),
            diag.ANSWERED: f"{self._answered():.5f}",
        }
        level = diag.ERROR if self.fault else diag.OK
        self.pub_diag.publish(
            diagnostics_msg(self.physics.t, diag.SIMULATOR, level, message, values)
        )

    def _answered(self) -> float:
        """The fraction of published states that their own command answered."""
        return self.answered / self.published if self.published else float("nan")


def main(args=None) -> int:
    return run_nodes([SimulatorNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
