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

The node is built with its command path (:mod:`arm_sim.command_paths`): over DDS
from a controller elsewhere (the default), or the controller's loop inside the
simulator's tick (``bringup --composed``).

Threads: the core's outputs (states, logs) are collected under the core's lock
into an outbox and published after it is released: by the executor thread itself
in lockstep, by a publishing thread (:class:`arm_msgs_py.handoff.Handoff`) when
the stepping thread ticks (real time, a fault).  Nothing is published or logged
under the core's lock, and the stepping thread never waits on the transport.
"""

from __future__ import annotations

import threading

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

from arm_msgs_py import names
from arm_msgs_py.convert import (
    ClockFiller,
    JointStateFiller,
    MarkersFiller,
    PoseFiller,
    WrenchFiller,
    diagnostics_msg,
)
from arm_msgs_py.handoff import Handoff
from arm_msgs_py.paramspec import defaults
from arm_msgs_py.realtime import ProcessPolicy, effective_parameters, priority
from arm_msgs_py.ros_params import ConfigurationPublisher, declare_specs
from arm_msgs_py.ros_qos import CLOCK_QOS, TOPIC_QOS, VIEW_QOS
from arm_msgs_py.sources import new_graph_id
from arm_msgs_py.spin import RejectLog, log_at, run_nodes
from arm_msgs_py.unlocked import loop_publisher
from arm_sim.arm_params import joint_limits
from arm_sim.command_paths import CommandPath, DdsCommands
from arm_sim.deadline import DeadlineLoop
from arm_sim.registry import all_parameter_names
from arm_sim.simulator_params import SIMULATOR
from arm_sim.simulator_report import diagnostics, stop_line
from arm_sim.stepping import PROTOCOL_PARAMS, SteppingCore
from arm_sim.urdf import arm_urdf

__all__ = ["SimulatorNode", "main"]

# real time, before the first command: the initial state again this often; lockstep,
# a state waiting past command_timeout goes out again (for every path: the trajectory
# hears the states over DDS even when the controller is composed)
STATE_REPEAT_S = 0.1


class SimulatorNode(Node):
    """The ROS adapter of :class:`~arm_sim.stepping.SteppingCore`: commands in, the
    core's calls, states (and clock, pose, markers, diagnostics) out."""

    def __init__(self, path: CommandPath | None = None, **kwargs) -> None:
        super().__init__("simulator", **kwargs)
        self.path = DdsCommands() if path is None else path
        self.reject_log = RejectLog(self.get_logger())
        if self.get_parameter("use_sim_time").value:
            # the simulator is the clock: it stamps everything with its own time and
            # must not also follow (and wake up for) the /clock it publishes
            self.set_parameters([Parameter("use_sim_time", value=False)])
        self.p = declare_specs(self, SIMULATOR.specs, self._on_params, all_parameter_names)
        self.physics, q0, qd0, obstacles, _ = SIMULATOR.validate(self.p)
        self.params = SIMULATOR.values(self.p)  # typed and frozen: a change makes a new one
        self.arm = self.physics.arm
        self.joint_names = self.arm.joint_names  # the URDF's, for a spatial arm
        self.physics.reset(q0, qd0)
        self.physics.warm_up()  # compiled before the first step, not on it
        # the per-tick messages, built once and filled in place
        self.state_out = JointStateFiller(self.joint_names)
        # this graph's identity, in every state (set once: nothing on the tick)
        self.graph = self.params.graph_id or new_graph_id()
        self.sender_id = f"{self.graph}/{new_graph_id()}"  # this process, in this graph
        self.state_out.msg.header.frame_id = self.sender_id
        self.pose_out = PoseFiller()
        self.clock_out = ClockFiller()
        # the executor thread's own (the watch's): never filled while the publisher fills
        self.watch_pose_out = PoseFiller()
        self.watch_clock_out = ClockFiller()
        # the frame's operational coordinates of the current state (the watch's), and the
        # same for the published messages ([theta, x, y] planar, [x, y, z, rx, ry, rz])
        self.X = np.zeros(len(self.arm.coordinates))
        self.X_out = np.zeros(len(self.arm.coordinates))
        self.lockstep = self.params.mode == "lockstep"
        base = 0 if self.lockstep else int(self.params.realtime_priority)
        # real time: the executor thread (commands; composed, setpoints and parameters) takes
        # the interpreter lock the stepping thread needs: below it, so that no other process
        # preempts it while it holds the lock (run_nodes and bringup apply it)
        self.executor_priority = priority("executor", base)
        # the outbox: what the core gives out under its lock, published after it (module doc)
        self.handoff = Handoff(name="sim-publish", priority=priority("publishing", base))
        self._emit_lock = threading.Lock()  # the executor's and the publishing thread's emits
        # the loop's topics: written with the interpreter lock released (arm_msgs_py.unlocked)
        self.pub_clock = loop_publisher(self, Clock, names.CLOCK, CLOCK_QOS)
        self.pub_state = loop_publisher(self, JointState, names.JOINT_STATES)
        self.pub_pose = loop_publisher(self, PoseStamped, names.EE_POSE)
        self.pub_markers = loop_publisher(self, MarkerArray, names.MARKERS, VIEW_QOS)
        self.pub_diag = self.create_publisher(
            DiagnosticArray, names.local(names.DIAGNOSTICS), VIEW_QOS
        )
        # the world is static: its markers are built once
        self.markers_out = MarkersFiller(
            obstacles.drawn_lines(),
            obstacles.band_lines(),
            self.params.path_length,
            solids=obstacles.primitives(),
        )
        # contacts (the MuJoCo engine's, with obstacles): the net force on its topic, the
        # points and arrows in the markers, counted on /diagnostics
        self.has_contacts = self.physics.reports_contacts and len(obstacles) > 0
        self.pub_contact = loop_publisher(self, WrenchStamped, names.CONTACT_FORCE)
        self.contact_out = WrenchFiller()
        self.contact_ticks = 0  # written and read under the core's lock only
        self.peak_contact_force = 0.0  # the same
        self._in_contact = False  # the emitting side's own
        self._stop_reported = False
        self._hold_reported = False
        self.core = SteppingCore(
            self.physics,
            self,
            lockstep=self.lockstep,
            state_repeat=STATE_REPEAT_S,
            **self._protocol(),
        )
        # real-time (and fault) stepping: its own thread, on absolute deadlines
        self.stepper = DeadlineLoop(
            self.physics.dt,
            self._tick,
            "sim-steps",
            priority=priority("stepping", base),
            on_priority_error=self.get_logger().warning,
            stamp=lambda: self.physics.t,  # the sim time of the worst tick
        )
        self.path.open(self)
        # the robot, as robot_state_publisher publishes it (latched: for Foxglove and bags)
        self.pub_description = self.create_publisher(
            String, names.local(names.ROBOT_DESCRIPTION), TOPIC_QOS[names.ROBOT_DESCRIPTION]
        )
        self.pub_description.publish(String(data=self._description()))
        # what runs, for every bag (stamped with the simulator's own time)
        self.config_out = ConfigurationPublisher(
            self, self.p, lambda: self.core.stamp_ns, graph=self.sender_id
        )
        self.config_out.publish()
        # wall timers (not /clock: we publish it): start-up / fault watch, diagnostics
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        self.watch = self.create_timer(0.01, self._watch, clock=wall)
        self.diag_timer = self.create_timer(1.0, self._publish_diagnostics, clock=wall)
        self.get_logger().info(
            f"{self.arm.n}-link arm, {self.physics.engine} engine, dt {self.physics.dt * 1e3:g} ms "
            f"x {self.physics.substeps} RK4, "
            f"mode {self.params.mode}; waiting for {self.params.wait_for_subscribers} subscriber(s) on {names.JOINT_STATES}"
        )

    def _description(self) -> str:
        """The URDF of the arm: a spatial arm's own file (its meshes by their package://
        URIs), a planar arm's written from its numbers."""
        if self.arm.urdf_path is not None:
            return self.arm.urdf_path.read_text()
        limits = joint_limits(self.p, self.arm.n)
        return arm_urdf(
            self.arm,
            self.joint_names,
            self.params.torque_limits or None,
            *(limits if limits is not None else (None, None)),
            radius=self.params.arm.link_radius,
        )

    def _protocol(self) -> dict:
        return {k: self.p[k] for k in PROTOCOL_PARAMS}

    def _tick(self) -> None:
        """One period of the stepping thread (real time, a fault): the step (composed:
        and the controller's answer), then the tick's outbox handed to the publisher."""
        with self.core.lock:
            self.path.tick()
            self.handoff.send()

    def publish_pending(self) -> None:
        """Publish what the core gave out (call it after a call into the core, off its
        lock): lockstep on this thread, in order; in real time on the publishing thread."""
        with self.core.lock:
            if not self.lockstep:
                self.handoff.send()
                return
            batch = self.handoff.take()
        for fn, args in batch:
            fn(*args)

    # ---------------------------------------------------------------- parameters
    def _on_params(self, changes: dict) -> None:
        self.p.update(changes)  # the physics parameters are read-only; the rest apply at once
        self.params = SIMULATOR.values(self.p)  # one new value: a reader sees old or new
        if hasattr(self, "core"):
            self.core.set(**{k: v for k, v in changes.items() if k in PROTOCOL_PARAMS})
            self.publish_pending()  # a held state that was let go (hold_at)
        if hasattr(self, "config_out"):
            self.config_out.publish(changes)

    # ------------------------------------------------------------- core outputs
    def state(self, stamp_ns: int, ticks: int) -> None:
        """The core's state for ``stamp_ns`` (under its lock): to the command path, and
        into the outbox (copies: the physics steps on)."""
        ph = self.physics
        self.path.state(stamp_ns, ph.q, ph.qd)
        contacts = ph.contacts  # a new object each step
        if self.has_contacts and len(contacts.points):
            self.contact_ticks += 1
            self.peak_contact_force = max(self.peak_contact_force, float(np.hypot(*contacts.total)))
        self.handoff.defer(
            self._emit, stamp_ns, ticks, ph.q.copy(), ph.qd.copy(), ph.tau_applied.copy(), contacts
        )

    def _emit(self, stamp_ns: int, ticks: int, q, qd, tau, contacts) -> None:
        with self._emit_lock:  # the fillers are filled in place
            self._emit_locked(stamp_ns, ticks, q, qd, tau, contacts)

    def _emit_locked(self, stamp_ns: int, ticks: int, q, qd, tau, contacts) -> None:
        # the state first: it is what the controller waits for
        self.pub_state.publish(self.state_out.fill(stamp_ns, q, qd, tau))
        p = self.params
        if self.core.clock_due(ticks):
            self.pub_clock.publish(self.clock_out.fill(stamp_ns))
        X = self.X_out
        self.arm.end_effector(q, X)
        if ticks % p.pose_every == 0 and self.pub_pose.get_subscription_count():
            self.pub_pose.publish(self.pose_out.fill(stamp_ns, *self.arm.pose(X)))
        if self.has_contacts:
            self._contacts(stamp_ns, contacts)
        if ticks % p.marker_every == 0:
            self.markers_out.add_path_point(*self.arm.pose(X)[0])
            if self.has_contacts:
                self.markers_out.set_contacts(contacts.points, contacts.forces)
            if self.pub_markers.get_subscription_count():
                # serialized in Python from the point arrays (MarkersFiller.fill_bytes: 0.1 ms
                # at 200 path points, against 0.4 ms through Point messages), where the
                # stepping thread can take the interpreter lock back
                self.pub_markers.publish(
                    self.markers_out.fill_bytes(stamp_ns, self.arm.joint_positions(q))
                )

    def _contacts(self, stamp_ns: int, c) -> None:
        """The net contact force on its topic: every tick in contact, and one zero after."""
        touching = len(c.points) > 0
        if touching or self._in_contact:
            self.pub_contact.publish(self.contact_out.fill(stamp_ns, c.points, c.forces))
        self._in_contact = touching

    def stepping(self, on: bool) -> None:
        if on:
            self.stepper.start()
        else:
            self.stepper.pause()  # never waits: a tick already running finds nothing to do

    def log(self, level: str, message: str) -> None:
        """The core's log line, into the outbox: logged off the core's lock."""
        self.handoff.defer(log_at, self.get_logger(), level, message)

    def _watch(self) -> None:
        check = self.path.graph_check()
        if check is not None:  # one call site per severity (rclpy requires it)
            if check[0] == "error":
                self.get_logger().error(check[1])
            elif check[0] == "warning":
                self.get_logger().warning(check[1])
            else:
                self.get_logger().info(check[1])
        core = self.core
        if core.stopped:  # keep the final time visible to late or lossy /clock subscribers
            self.pub_clock.publish(self.watch_clock_out.fill(core.stamp_ns))
            if not self._stop_reported:  # the stop on /diagnostics at once, not within 1 s
                self._stop_reported = True
                self._publish_diagnostics()
            return
        if core.holding != self._hold_reported:  # a hold on /diagnostics at once (bringup)
            self._hold_reported = core.holding
            self._publish_diagnostics()
        subscribed = self.pub_state.get_subscription_count() >= self.params.wait_for_subscribers
        ready = subscribed and self.path.ready()
        was_started = core.started
        with core.lock:
            self.path.watch(ready)
            awaiting = core.awaiting_first_command
            stamp_ns, q = core.stamp_ns, self.physics.q.copy()
        self.publish_pending()
        if core.started and not was_started:
            subs = self.pub_state.get_subscription_count()
            self.get_logger().info(f"starting: {subs} subscriber(s) on {names.JOINT_STATES}")
        if awaiting:
            # until the first command: the initial pose again, for a trajectory node whose
            # pose subscription matched after the first state went out (it starts from it)
            X = self.X
            self.arm.end_effector(q, X)
            self.pub_pose.publish(self.watch_pose_out.fill(stamp_ns, *self.arm.pose(X)))

    # ------------------------------------------------------------------ figures
    @property
    def late_ticks(self) -> int:
        """Real-time steps that started more than one period after their deadline."""
        return self.stepper.late

    def quiesce(self) -> None:
        """No step after this, and everything stepped is published (before the graph's
        messages are flushed to the recorder at a stop)."""
        self.stepper.close()
        with self.core.lock:
            self.handoff.send()
        self.handoff.close()

    def destroy_node(self) -> None:
        self.quiesce()  # no step (and no publish) after this
        self.get_logger().info(stop_line(self))
        super().destroy_node()

    def _publish_diagnostics(self) -> None:
        t, level, message, values = diagnostics(self)
        self.pub_diag.publish(diagnostics_msg(t, self.get_name(), level, message, values))


def process_policy(args) -> ProcessPolicy:
    """The real-time set-up of a simulator process, from the mode its arguments give it
    (``-p mode:=realtime``, a params file): the same as bringup's (arm_msgs_py.realtime)."""
    p = {**defaults(SIMULATOR.specs), **effective_parameters(args, "simulator")}
    try:
        base = int(p["realtime_priority"])
    except (TypeError, ValueError):
        base = 0  # the node refuses the value itself, with the reason
    return ProcessPolicy.for_process(p["mode"] == "realtime", base)


def main(args=None) -> int:
    return run_nodes([SimulatorNode], args, policy=process_policy)


if __name__ == "__main__":
    raise SystemExit(main())
