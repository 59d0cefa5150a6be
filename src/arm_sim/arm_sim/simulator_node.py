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

Composed (``bringup --composed``): the controller node lives in this process and
its loop runs inside the simulator's (:class:`arm_control.composed.ComposedLoop`,
attached with :meth:`SimulatorNode.attach`): no command subscription, the
command path never leaves the loop.  In real time (either way) what a tick
publishes goes through a bounded hand-off (:class:`arm_msgs_py.handoff.Handoff`)
to a publishing thread: the stepping thread never waits on the transport.
"""

from __future__ import annotations

import time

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
from arm_msgs_py.cdr import marker_array_bytes, read_joint_state
from arm_msgs_py.convert import (
    ClockFiller,
    JointStateFiller,
    MarkersFiller,
    PoseFiller,
    WrenchFiller,
    diagnostics_msg,
)
from arm_msgs_py.handoff import Handoff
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

STATE_REPEAT_S = 0.1  # real time, before the first command: the initial state again, this often


class SimulatorNode(Node):
    """The ROS adapter of :class:`~arm_sim.stepping.SteppingCore`: commands in, the
    core's calls, states (and clock, pose, markers, diagnostics) out."""

    def __init__(self, composed: bool = False, **kwargs) -> None:
        super().__init__("simulator", **kwargs)
        self.composed = None  # the ComposedLoop, once attached (composed mode)
        self._composed_ready = lambda: True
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
        # the executor thread's own (the watch's): never filled while the publisher fills
        self.watch_pose_out = PoseFiller()
        self.watch_clock_out = ClockFiller()
        self.X = np.zeros(3)  # end-effector [theta, x, y] of the current state (the watch's)
        self.X_out = np.zeros(3)  # the same, for the published messages
        self.lockstep = self.p["mode"] == "lockstep"
        # real time: the executor thread (commands; composed, setpoints and parameters) takes
        # the interpreter lock the stepping thread needs: just below it, so that no other
        # process preempts it while it holds the lock (run_nodes and bringup apply it)
        self.executor_priority = 0 if self.lockstep else max(0, self.p["realtime_priority"] - 2)
        # real time: what a tick publishes, handed to a publishing thread at its end
        # (its thread just below the stepping thread's priority: see docs/realtime.md)
        self.handoff = (
            None
            if self.lockstep
            else Handoff(name="simulator-publish", priority=max(0, self.p["realtime_priority"] - 1))
        )
        self.pub_clock = self.create_publisher(Clock, names.CLOCK, CLOCK_QOS)
        self.pub_state = self.create_publisher(
            JointState, names.JOINT_STATES, TOPIC_QOS[names.JOINT_STATES]
        )
        self.pub_pose = self.create_publisher(PoseStamped, names.EE_POSE, TOPIC_QOS[names.EE_POSE])
        self.pub_markers = self.create_publisher(MarkerArray, names.MARKERS, VIEW_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, VIEW_QOS)
        # read raw and decoded by arm_msgs_py.cdr: no rclpy message is built per command;
        # composed, the commands come from the loop itself (the controller's are published
        # for the recorder and anyone watching, never taken back)
        self.sub_cmd = (
            None
            if composed
            else self.create_subscription(
                JointState, names.COMMANDS, self._on_command_bytes, CONTROL_QOS, raw=True
            )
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
        self._state_repeated = 0.0  # when the initial state was last repeated (monotonic)
        self.commanders = SinglePublisher(names.COMMANDS, "the controller")
        self.core = SteppingCore(self.physics, self, lockstep=self.lockstep, **self._protocol())
        # real-time (and fault) stepping: its own thread, on absolute deadlines
        self.stepper = DeadlineLoop(
            self.physics.dt,
            self._tick,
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

    def attach(self, composed, ready=lambda: True) -> None:
        """Composed mode: run ``composed`` (an :class:`arm_control.composed.ComposedLoop`
        around this node's core) in the stepping loop; ``ready()``: the controller's side
        of the start (its setpoint publisher is there)."""
        if self.sub_cmd is not None:
            raise RuntimeError("attach: this simulator was not built composed")
        self.composed = composed
        self._composed_ready = ready

    def _tick(self) -> None:
        """One real-time period (the stepping thread): the step (composed: and the
        controller's answer), then the tick's publications handed over."""
        core = self.core
        with core.lock:
            if self.composed is not None:
                self.composed.tick()
            else:
                core.realtime_tick()
            if self.handoff is not None:
                self.handoff.send()

    # ---------------------------------------------------------------- parameters
    def _on_params(self, changes: dict) -> None:
        self.p.update(changes)  # the physics parameters are read-only; the rest apply at once
        if hasattr(self, "core"):
            self.core.set(**{k: v for k, v in changes.items() if k in PROTOCOL_PARAMS})
        if hasattr(self, "config_out"):
            self.config_out.publish(changes)

    # ------------------------------------------------------------- core outputs
    def state(self, stamp_ns: int, ticks: int) -> None:
        """Publish the current state (called by the core, under its lock): composed, to
        the controller's loop first; in real time through the hand-off (copies: the
        physics steps on), else at once."""
        ph = self.physics
        if self.composed is not None:
            self.composed.state(stamp_ns, ph.q, ph.qd)
        if self.handoff is not None:
            self.handoff.defer(
                self._emit,
                stamp_ns,
                ticks,
                ph.q.copy(),
                ph.qd.copy(),
                ph.tau_applied.copy(),
                ph.contacts,  # a new object each step
            )
        else:
            self._emit(stamp_ns, ticks, ph.q, ph.qd, ph.tau_applied, ph.contacts)

    def _emit(self, stamp_ns: int, ticks: int, q, qd, tau, contacts) -> None:
        # the state first: it is what the controller waits for
        self.pub_state.publish(self.state_out.fill(stamp_ns, q, qd, tau))
        p = self.p
        if ticks % p["clock_every"] == 0:
            self.pub_clock.publish(self.clock_out.fill(stamp_ns))
        X = self.X_out
        self.arm.end_effector(q, X)
        if ticks % p["pose_every"] == 0 and self.pub_pose.get_subscription_count():
            self.pub_pose.publish(self.pose_out.fill(stamp_ns, X[0], X[1], X[2]))
        if self.has_contacts:
            self._contacts(stamp_ns, contacts)
        if ticks % p["marker_every"] == 0:
            self.markers_out.add_path_point(X[1], X[2])
            if self.has_contacts:
                self.markers_out.set_contacts(contacts.points, contacts.forces)
            if self.pub_markers.get_subscription_count():
                msg = self.markers_out.fill(stamp_ns, self.arm.joint_positions(q))
                # real time: serialized here, in Python, where the stepping thread can take
                # the interpreter lock back; rclpy's own conversion holds it for ~0.3 ms
                self.pub_markers.publish(marker_array_bytes(msg) if self.handoff else msg)

    def _contacts(self, stamp_ns: int, c) -> None:
        """The net contact force on its topic: every tick in contact, and one zero after."""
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
        if self.sub_cmd is not None:
            line = self.commanders.update(self.sub_cmd.get_publisher_count())
            if line is not None:
                if self.commanders.mixed:  # one call site per severity (rclpy requires it)
                    self.get_logger().error(line)
                else:
                    self.get_logger().info(line)
        core = self.core
        if core.stopped:  # keep the final time visible to late or lossy /clock subscribers
            self.pub_clock.publish(self.watch_clock_out.fill(core.stamp_ns))
            if not self._stop_reported:  # the stop on /diagnostics at once, not within 1 s
                self._stop_reported = True
                self._publish_diagnostics()
            return
        subscribed = self.pub_state.get_subscription_count() >= self.p["wait_for_subscribers"]
        if self.sub_cmd is None:  # composed: the controller is here; its setpoints?
            ready = subscribed and self.composed is not None and self._composed_ready()
        else:
            ready = subscribed and (not self.lockstep or self.sub_cmd.get_publisher_count() > 0)
        was_started = core.started
        with core.lock:
            if self.composed is not None:
                self.composed.watch(ready)
            else:
                core.watch(ready)
            if self.handoff is not None:
                self.handoff.send()
        if core.started and not was_started:
            subs = self.pub_state.get_subscription_count()
            self.get_logger().info(f"starting: {subs} subscriber(s) on {names.JOINT_STATES}")
        with core.lock:
            if core.awaiting_first_command:
                # until the first command: repeat the initial pose, for a trajectory node whose
                # pose subscription matched after the first state went out (it starts from it)
                X = self.X
                self.arm.end_effector(self.physics.q, X)
                self.pub_pose.publish(self.watch_pose_out.fill(core.stamp_ns, X[0], X[1], X[2]))
                # real time holds the arm until the first command: a controller whose state
                # reader matched after the first state went out would never hear one, so the
                # state is repeated while no command comes (the core's own waits unchanged)
                now = time.monotonic()
                if (
                    self.handoff is not None
                    and self.sub_cmd is not None  # composed: the loop has it already
                    and core.start_wall is not None
                    and now - max(core.start_wall, self._state_repeated) >= STATE_REPEAT_S
                ):
                    self._state_repeated = now
                    self.state(core.stamp_ns, 0)
                    self.handoff.send()

    # ------------------------------------------------------------------ figures
    @property
    def late_ticks(self) -> int:
        """Real-time steps that started more than one period after their deadline."""
        return self.stepper.late

    def quiesce(self) -> None:
        """No step after this, and everything stepped is published (before the graph's
        messages are flushed to the recorder at a stop)."""
        self.stepper.close()
        if self.handoff is not None:
            with self.core.lock:
                self.handoff.send()
            self.handoff.close()

    def destroy_node(self) -> None:
        self.quiesce()  # no step (and no publish) after this
        core = self.core
        self.get_logger().info(
            f"stopping after {core.stats.ticks} ticks: {core.rate():.0f} ticks/s, late ticks {self.late_ticks}, "
            f"state-to-command latency p50 {core.latency(50):.0f} us, p99 {core.latency(99):.0f} us, "
            f"answered {100.0 * core.answered():.2f} %, "
            f"worst lateness {self.stepper.max_lateness * 1e6:.0f} us "
            f"(at monotonic {self.stepper.max_lateness_at:.3f} s)"
            + (
                f", publish batches dropped {self.handoff.dropped}, publish errors {self.handoff.errors}"
                + (f" (last: {self.handoff.last_error})" if self.handoff.errors else "")
                if self.handoff is not None
                else ""
            )
        )
        super().destroy_node()

    def _publish_diagnostics(self) -> None:
        core = self.core
        with core.lock:  # one consistent snapshot of the core (the percentiles after it)
            status = core.status()
            s = core.stats
            latencies = s.latencies.values()
            values = {
                diag.SIM_TIME: f"{self.physics.t:.6f}",
                diag.TICKS: s.ticks,
                diag.TICKS_PER_S: f"{core.rate():.1f}",
                diag.LATE_TICKS: self.late_ticks,
                diag.MAX_LATENESS_US: f"{self.stepper.max_lateness * 1e6:.0f}",
                diag.REJECTED_COMMANDS: s.rejected,
                diag.STALE_COMMANDS: s.stale,
                diag.COMMAND_FAULTS: s.faults,
                diag.SATURATED: self.physics.saturated.tolist(),
                diag.ANSWERED: f"{core.answered():.5f}",
                diag.ENGINE: self.physics.engine,
                diag.COMMAND_PUBLISHERS: self.commanders.publishers,
                diag.LOOP: "separate" if self.sub_cmd is not None else "composed",
                diag.PUBLISH_DROPPED: self.handoff.dropped if self.handoff else 0,
                diag.PUBLISH_ERRORS: self.handoff.errors if self.handoff else 0,
                diag.CONTACT_TICKS: self.contact_ticks,
                diag.PEAK_CONTACT_FORCE: f"{self.peak_contact_force:.3f}",
            }
            t = self.physics.t
        values[diag.LATENCY_P50_US] = f"{core.latency(50, latencies):.0f}"
        values[diag.LATENCY_P99_US] = f"{core.latency(99, latencies):.0f}"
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
