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

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from arm_msgs_py import diagnostics as diag
from arm_msgs_py import names
from arm_msgs_py.cdr import read_joint_state
from arm_msgs_py.convert import (
    ClockFiller,
    JointStateFiller,
    MarkersFiller,
    PoseFiller,
    WrenchFiller,
    diagnostics_msg,
)
from arm_msgs_py.parse import MessageError, parse_command
from arm_msgs_py.ros_params import ConfigurationPublisher, declare_specs
from arm_msgs_py.ros_qos import CLOCK_QOS, CONTROL_QOS, TOPIC_QOS, VIEW_QOS
from arm_msgs_py.sources import SinglePublisher
from arm_msgs_py.spin import REALTIME_SWITCH_INTERVAL, RejectLog, log_at, run_nodes
from arm_sim.deadline import DeadlineLoop
from arm_sim.node_params import SIMULATOR, joint_limits
from arm_sim.registry import all_parameter_names
from arm_sim.stepping import PROTOCOL_PARAMS, SteppingCore
from arm_sim.urdf import arm_urdf

__all__ = ["SimulatorNode", "main"]


class SimulatorNode(Node):
    """The ROS adapter of :class:`~arm_sim.stepping.SteppingCore`: commands in, the
    core's calls, states (and clock, pose, markers, diagnostics) out."""

    def __init__(self, **kwargs) -> None:
        super().__init__("simulator", **kwargs)
        self.reject_log = RejectLog(self.get_logger())
        if self.get_parameter("use_sim_time").value:
            # the simulator is the clock: it stamps everything with its own time and
            # must not also follow (and wake up for) the /clock it publishes
            self.set_parameters([Parameter("use_sim_time", value=False)])
        self.p = declare_specs(self, SIMULATOR.specs, self._on_params, all_parameter_names)
        self.physics, q0, qd0, obstacles, _ = SIMULATOR.validate(self.p)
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
        self.pub_state = self.create_publisher(
            JointState, names.JOINT_STATES, TOPIC_QOS[names.JOINT_STATES]
        )
        self.pub_pose = self.create_publisher(PoseStamped, names.EE_POSE, TOPIC_QOS[names.EE_POSE])
        self.pub_markers = self.create_publisher(MarkerArray, names.MARKERS, VIEW_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, VIEW_QOS)
        # read raw and decoded by arm_msgs_py.cdr: no rclpy message is built per command
        self.sub_cmd = self.create_subscription(
            JointState, names.COMMANDS, self._on_command_bytes, CONTROL_QOS, raw=True
        )
        # the world is static: its markers are built once
        self.markers_out = MarkersFiller(
            obstacles.drawn_lines(), obstacles.band_lines(), self.p["path_length"]
        )
        # contacts (the MuJoCo engine's, with obstacles): the net force on its topic, the
        # points and arrows in the markers, counted on /diagnostics
        self.has_contacts = self.physics.engine == "mujoco" and len(obstacles) > 0
        self.pub_contact = self.create_publisher(
            WrenchStamped, names.CONTACT_FORCE, TOPIC_QOS[names.CONTACT_FORCE]
        )
        self.contact_out = WrenchFiller()
        self.contact_ticks = 0
        self.peak_contact_force = 0.0
        self._in_contact = False
        self._stop_reported = False
        self.commanders = SinglePublisher(names.COMMANDS, "the controller")
        self.core = SteppingCore(self.physics, self, lockstep=self.lockstep, **self._protocol())
        # real-time (and fault) stepping: its own thread, on absolute deadlines
        self.stepper = DeadlineLoop(
            self.physics.dt,
            self.core.realtime_tick,
            "simulator-steps",
            priority=self.p["realtime_priority"] if not self.lockstep else 0,
            on_priority_error=self.get_logger().warning,
        )
        # the robot, as robot_state_publisher publishes it (latched: for Foxglove and bags)
        self.pub_description = self.create_publisher(
            String, names.ROBOT_DESCRIPTION, TOPIC_QOS[names.ROBOT_DESCRIPTION]
        )
        limits = joint_limits(self.p, self.arm.n)
        self.pub_description.publish(
            String(
                data=arm_urdf(
                    self.arm,
                    self.joint_names,
                    self.p["torque_limits"] or None,
                    *(limits if limits is not None else (None, None)),
                    radius=self.p["arm.link_radius"],
                )
            )
        )
        # what runs, for every bag (stamped with the simulator's own time)
        self.config_out = ConfigurationPublisher(self, self.p, lambda: self.core.stamp_ns)
        self.config_out.publish()
        # wall timers (not /clock: we publish it): start-up / fault watch, diagnostics
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        self.watch = self.create_timer(0.01, self._watch, clock=wall)
        self.diag_timer = self.create_timer(1.0, self._publish_diagnostics, clock=wall)
        self.get_logger().info(
            f"{self.arm.n}-link arm, {self.physics.engine} engine, dt {self.physics.dt * 1e3:g} ms "
            f"x {self.physics.substeps} RK4, "
            f"mode {self.p['mode']}; waiting for {self.p['wait_for_subscribers']} subscriber(s) on {names.JOINT_STATES}"
        )

    def _protocol(self) -> dict:
        return {k: self.p[k] for k in PROTOCOL_PARAMS}

    # ---------------------------------------------------------------- parameters
    def _on_params(self, changes: dict) -> None:
        self.p.update(changes)  # the physics parameters are read-only; the rest apply at once
        if hasattr(self, "core"):
            self.core.set(**{k: v for k, v in changes.items() if k in PROTOCOL_PARAMS})
        if hasattr(self, "config_out"):
            self.config_out.publish(changes)

    # ------------------------------------------------------------- core outputs
    def state(self, stamp_ns: int, ticks: int) -> None:
        """Publish the current state (called by the core, under its lock)."""
        ph = self.physics
        # the state first: it is what the controller waits for
        self.pub_state.publish(self.state_out.fill(stamp_ns, ph.q, ph.qd, ph.tau_applied))
        p = self.p
        if ticks % p["clock_every"] == 0:
            self.pub_clock.publish(self.clock_out.fill(stamp_ns))
        X = self.X
        self.arm.end_effector(ph.q, X)
        if ticks % p["pose_every"] == 0 and self.pub_pose.get_subscription_count():
            self.pub_pose.publish(self.pose_out.fill(stamp_ns, X[0], X[1], X[2]))
        if self.has_contacts:
            self._contacts(stamp_ns)
        if ticks % p["marker_every"] == 0:
            self.markers_out.add_path_point(X[1], X[2])
            if self.has_contacts:
                c = ph.contacts
                self.markers_out.set_contacts(c.points, c.forces)
            if self.pub_markers.get_subscription_count():
                self.pub_markers.publish(
                    self.markers_out.fill(stamp_ns, self.arm.joint_positions(ph.q))
                )

    def _contacts(self, stamp_ns: int) -> None:
        """The net contact force on its topic: every tick in contact, and one zero after."""
        c = self.physics.contacts
        touching = len(c.points) > 0
        if touching:
            self.contact_ticks += 1
            self.peak_contact_force = max(self.peak_contact_force, float(np.hypot(*c.total)))
        if touching or self._in_contact:
            self.pub_contact.publish(self.contact_out.fill(stamp_ns, c.points, c.forces))
        self._in_contact = touching

    def stepping(self, on: bool) -> None:
        if on:
            self.stepper.start()
        else:
            self.stepper.pause()  # never waits: a tick already running finds nothing to do

    def log(self, level: str, message: str) -> None:
        log_at(self.get_logger(), level, message)

    # ------------------------------------------------------------------ inputs
    def _on_command_bytes(self, data: bytes) -> None:
        if self.commanders.mixed:  # two graphs on one domain: never mixed
            self.core.reject()
            self.reject_log(f"command: {self.commanders.reason}")
            return
        try:
            msg = read_joint_state(data, names.COMMANDS)
            stamp_ns, tau = parse_command(msg, self.joint_names)
        except MessageError as exc:
            self.core.reject()
            self.reject_log(f"command: {exc}")
            return
        reason = self.core.command(stamp_ns, tau)
        if reason is not None:
            self.reject_log(f"command: {names.COMMANDS}: {reason}")

    def _watch(self) -> None:
        line = self.commanders.update(self.sub_cmd.get_publisher_count())
        if line is not None:
            if self.commanders.mixed:  # one call site per severity (rclpy requires it)
                self.get_logger().error(line)
            else:
                self.get_logger().info(line)
        core = self.core
        if core.stopped:  # keep the final time visible to late or lossy /clock subscribers
            self.pub_clock.publish(self.clock_out.fill(core.stamp_ns))
            if not self._stop_reported:  # the stop on /diagnostics at once, not within 1 s
                self._stop_reported = True
                self._publish_diagnostics()
            return
        ready = self.pub_state.get_subscription_count() >= self.p["wait_for_subscribers"] and (
            not self.lockstep or self.sub_cmd.get_publisher_count() > 0
        )
        was_started = core.started
        core.watch(ready)
        if core.started and not was_started:
            subs = self.pub_state.get_subscription_count()
            self.get_logger().info(f"starting: {subs} subscriber(s) on {names.JOINT_STATES}")
        with core.lock:
            if core.awaiting_first_command:
                # until the first command: repeat the initial pose, for a trajectory node whose
                # pose subscription matched after the first state went out (it starts from it)
                X = self.X
                self.arm.end_effector(self.physics.q, X)
                self.pub_pose.publish(self.pose_out.fill(core.stamp_ns, X[0], X[1], X[2]))

    # ------------------------------------------------------------------ figures
    @property
    def late_ticks(self) -> int:
        """Real-time steps that started more than one period after their deadline."""
        return self.stepper.late

    def destroy_node(self) -> None:
        self.stepper.close()  # no step (and no publish) after this
        core = self.core
        self.get_logger().info(
            f"stopping after {core.stats.ticks} ticks: {core.rate():.0f} ticks/s, late ticks {self.late_ticks}, "
            f"state-to-command latency p50 {core.latency(50):.0f} us, p99 {core.latency(99):.0f} us, "
            f"answered {100.0 * core.answered():.2f} %"
        )
        super().destroy_node()

    def _publish_diagnostics(self) -> None:
        core = self.core
        with core.lock:  # one consistent snapshot of the core
            status = core.status()
            s = core.stats
            values = {
                diag.SIM_TIME: f"{self.physics.t:.6f}",
                diag.TICKS: s.ticks,
                diag.TICKS_PER_S: f"{core.rate():.1f}",
                diag.LATE_TICKS: self.late_ticks,
                diag.MAX_LATENESS_US: f"{self.stepper.max_lateness * 1e6:.0f}",
                diag.LATENCY_P50_US: f"{core.latency(50):.0f}",
                diag.LATENCY_P99_US: f"{core.latency(99):.0f}",
                diag.REJECTED_COMMANDS: s.rejected,
                diag.STALE_COMMANDS: s.stale,
                diag.COMMAND_FAULTS: s.faults,
                diag.SATURATED: self.physics.saturated.tolist(),
                diag.ANSWERED: f"{core.answered():.5f}",
                diag.ENGINE: self.physics.engine,
                diag.COMMAND_PUBLISHERS: self.commanders.publishers,
                diag.CONTACT_TICKS: self.contact_ticks,
                diag.PEAK_CONTACT_FORCE: f"{self.peak_contact_force:.3f}",
            }
            t = self.physics.t
        message = {
            "stopped": diag.STOPPED,
            "fault": "no command: safe torque applied",
        }.get(status, status)
        level = diag.ERROR if status == "fault" else diag.OK
        if self.commanders.mixed:
            level, message = diag.ERROR, self.commanders.reason
        self.pub_diag.publish(diagnostics_msg(t, self.get_name(), level, message, values))


def main(args=None) -> int:
    # a stepping thread waiting for the interpreter lock gets it within a quarter period
    return run_nodes([SimulatorNode], args, switch_interval=REALTIME_SWITCH_INTERVAL)


if __name__ == "__main__":
    raise SystemExit(main())
