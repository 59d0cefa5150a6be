"""The trajectory node: publishes /arm/setpoint one control period ahead.

On the first state (t_0) it starts the trajectory from the measured pose (the
joint angles of /joint_states and the arm's forward kinematics of them) when
``start_from_measured`` is set, and publishes the setpoint for t_0.  From then
on it keeps the setpoints of the next ``lookahead`` periods published (dt
learned from the state stamps), in bursts of half that, so in lockstep the
setpoint a controller needs is there before the state it answers: the
trajectory is off the critical path.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from arm_control.goals import GoalError, plan_to_goal, plan_to_point
from arm_control.trajectory_input import parse_trajectory_input, plan_through_points
from arm_control.trajectory_params import TRAJECTORY
from arm_msgs_py import names, qos
from arm_msgs_py.cdr import header_frame_id, header_stamp_ns
from arm_msgs_py.configuration import parse_configuration
from arm_msgs_py.convert import SetpointFiller
from arm_msgs_py.parse import (
    MessageError,
    parse_joint_state,
    time_to_ns,
)
from arm_msgs_py.ros_params import ConfigurationPublisher, declare_specs
from arm_msgs_py.ros_qos import CLOCK_READER_QOS, CONTROL_QOS, TOPIC_QOS, profile
from arm_msgs_py.sources import GraphSources
from arm_msgs_py.spin import RejectLog, log_at, run_nodes
from arm_sim.model import PlanarArm
from arm_sim.registry import all_parameter_names

__all__ = ["TrajectoryNode", "main"]


class TrajectoryNode(Node):
    """The ROS adapter of :class:`~arm_control.schedule.SetpointSchedule`: states
    and /clock in, the schedule's calls, setpoints out; goals re-plan it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("trajectory", **kwargs)
        self.period_ns: int | None = None  # the simulator's control period, once heard
        self.reject_log = RejectLog(self.get_logger())
        self.p = declare_specs(self, TRAJECTORY.specs, self._on_params, all_parameter_names)
        self.params = TRAJECTORY.values(self.p)  # typed and frozen: a change makes a new one
        # the states of this graph's simulator only (arm_msgs_py.sources)
        self.simulators = GraphSources(names.JOINT_STATES, "the simulator", self.params.graph_id)
        self.pub = self.create_publisher(
            JointTrajectory, names.local(names.SETPOINT), TOPIC_QOS[names.SETPOINT]
        )
        self.state_sub = None
        self.create_subscription(
            Clock, names.local(names.CLOCK), self._on_raw_clock, CLOCK_READER_QOS, raw=True
        )
        self.create_subscription(
            PointStamped, names.local(names.GOAL), self._on_goal, TOPIC_QOS[names.GOAL]
        )
        self.create_subscription(
            JointTrajectory,
            names.local(names.JOINT_TRAJECTORY),
            self._on_joint_trajectory,
            TOPIC_QOS[names.JOINT_TRAJECTORY],
        )
        # the simulator's control period, from its configuration (latched): with it the
        # start publishes the whole lookahead at once (the states still confirm it)
        # (deeper than the writers' one sample: every node's newest arrives at once on joining)
        self.config_sub = self.create_subscription(
            String,
            names.local(names.CONFIGURATION),
            self._on_configuration,
            profile(qos.CONFIGURATION_READER),
        )
        self.goals_taken = 0
        self.trajectories_taken = 0
        self.rejected = 0
        self._configure(TRAJECTORY.validate(self.p))
        # it listens to states (and so starts) only once its setpoint publisher has matched
        # a subscriber (the controller, on the writer's side): the first setpoint is delivered
        self._listening = False
        self._readers = 0  # the setpoint readers matched, as last seen
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.01, self._watch, clock=wall)
        # what runs, for every bag
        self.config_out = ConfigurationPublisher(self, self.p, graph=self.params.graph_id)
        self.config_out.publish()

    def _configure(self, setup) -> None:
        """Everything derived from the parameters, for the start and for a reconfigure
        before the start: the schedule, the setpoint message of its coordinates, the
        joint names of the states."""
        self.setup = setup
        self.schedule = setup.schedule(self)
        if self.period_ns is not None:
            self.schedule.period(self.period_ns)
        self.joint_names = setup.arm.joint_names  # of /joint_states
        coords = setup.trajectory.coordinates
        self.setpoint_out = SetpointFiller(coords)
        self._warm_up(setup)
        self.get_logger().info(
            f"{self.params.kind} trajectory of {list(coords)} over {setup.trajectory.times.tolist()} s"
        )

    def _on_params(self, changes: dict) -> None:
        started = hasattr(self, "schedule") and self.schedule.started
        merged = {**self.p, **changes}
        if started and set(changes) <= {"goal_speed"}:
            TRAJECTORY.validate(merged)  # raises with the reason
            self.p, self.params = merged, TRAJECTORY.values(merged)
            self.config_out.publish(changes)
            return
        if started:
            raise ValueError(
                "the trajectory is running; its parameters (but goal_speed) can change before "
                "it starts only"
            )
        setup = TRAJECTORY.validate(merged)  # raises with the reason
        self.p, self.params = merged, TRAJECTORY.values(merged)
        if hasattr(self, "schedule"):  # not while the node is being built
            self._configure(setup)
        if hasattr(self, "config_out"):
            self.config_out.publish(changes)

    # ----------------------------------------------------------- schedule outputs
    def setpoint(self, stamp_ns: int, ref) -> None:
        if self.pub is not None:  # (None: it left the topic at its stop_time)
            self.pub.publish(self.setpoint_out.fill(stamp_ns, ref))

    def log(self, level: str, message: str) -> None:
        log_at(self.get_logger(), level, message)

    # ------------------------------------------------------------------ inputs
    def _on_goal(self, msg: PointStamped) -> None:
        """Re-plan to the point from the last setpoint published: a planar arm's x, y
        (:func:`arm_control.goals.plan_to_goal`), a spatial arm's hand x, y, z with its
        orientation held (:func:`arm_control.goals.plan_to_point`); a goal that cannot be
        taken is logged with the reason and changes nothing."""
        arm, world, speed = self.setup.arm, self.setup.world, self.params.goal_speed
        planar = isinstance(arm, PlanarArm)
        point = (msg.point.x, msg.point.y) if planar else (msg.point.x, msg.point.y, msg.point.z)
        shown = ", ".join(f"{float(v):.3f}" for v in point)
        try:
            if msg.header.frame_id not in ("", names.WORLD_FRAME):
                raise GoalError(
                    f"frame {msg.header.frame_id!r}: goals are points in {names.WORLD_FRAME!r}"
                )
            if planar:
                lengths = arm.link_lengths

                def plan(trajectory, t):
                    return plan_to_goal(trajectory, t, point, speed, lengths, world)
            else:
                sphere = arm.reach_sphere()

                def plan(trajectory, t):
                    return plan_to_point(trajectory, t, point, speed, sphere, world)

            t, new = self.schedule.replan(plan)
        except GoalError as exc:
            self.get_logger().warning(f"goal ({shown}) rejected: {exc}")
            return
        self.goals_taken += 1
        what = "x, y" if planar else "x, y, z (the orientation held)"
        self.get_logger().info(
            f"goal ({shown}) m: {what} re-planned from t = {t:.3f} s, there at t = {new.tf:.3f} s"
        )

    def _on_joint_trajectory(self, msg: JointTrajectory) -> None:
        """Re-plan through a whole trajectory's points from the last setpoint published
        (:mod:`arm_control.trajectory_input`); one that cannot be taken is logged with the
        reason and changes nothing."""
        arm = self.setup.arm
        try:
            inp = parse_trajectory_input(msg)
            t, new = self.schedule.replan(
                lambda trajectory, t: plan_through_points(
                    trajectory, t, inp, arm.joint_names, arm.coordinates
                )
            )
        except (MessageError, GoalError) as exc:
            self.get_logger().warning(f"{names.JOINT_TRAJECTORY} rejected: {exc}")
            return
        self.trajectories_taken += 1
        self.get_logger().info(
            f"{names.JOINT_TRAJECTORY}: {inp.times.size} point(s) of {list(inp.names)} taken: "
            f"re-planned from t = {t:.6f} s, the last point at t = {new.tf:.6f} s"
        )

    def _warm_up(self, setup) -> None:
        """Everything the first state's answer runs, once now: the kernels (compiled or
        loaded from the cache), the message type supports (loaded on first use), the
        start.  In lockstep the controller waits for that answer, up to setpoint_timeout
        of wall time, and on a loaded machine a first use costs a good part of it."""
        q = np.zeros(setup.arm.n)
        state = JointState(name=list(self.joint_names), position=q.tolist())
        state.velocity = state.position
        parse_joint_state(
            deserialize_message(serialize_message(state), JointState), self.joint_names
        )
        rehearsal = setup.schedule(_Discard())
        rehearsal.period(1_000_000)
        rehearsal.state(0, q)  # the start: kinematics, the new plan, its samples
        serialize_message(self.setpoint_out.fill(0, setup.trajectory.sample(setup.trajectory.t0)))

    def _reject(self, reason: str) -> None:
        self.rejected += 1
        self.reject_log(reason)

    def _on_raw_state(self, data: bytes) -> None:
        if not self.simulators.take(header_frame_id(data), time.monotonic()):
            return  # another graph's simulator
        try:
            if self.schedule.started:  # only the stamp is needed now
                self.schedule.state(header_stamp_ns(data))
            else:  # the start needs the joint angles
                msg = deserialize_message(data, JointState)
                _, q, _, _ = parse_joint_state(msg, self.joint_names)
                self.schedule.state(time_to_ns(msg.header.stamp), q)
        except MessageError as exc:
            self._reject(str(exc))
            return
        self._after_event()

    def _on_configuration(self, msg: String) -> None:
        try:
            config = parse_configuration(msg.data)
        except MessageError:
            return  # not ours to judge: the recorder keeps it, analyze reports it
        period = config.parameters.get("control_period")
        if config.node != "simulator" or not isinstance(period, (int, float)):
            return
        if self.simulators.another_graph(config.graph):
            return  # another graph's simulator
        if not (1e-6 <= period <= 1.0):  # math.isfinite too: NaN fails both
            return
        if self.period_ns is None:
            self.get_logger().info(
                f"control period {period * 1e3:g} ms (the simulator's): the start publishes "
                f"{self.params.lookahead} periods ahead at once"
            )
        self.period_ns = int(round(period * 1e9))
        self.schedule.period(self.period_ns)

    def _on_raw_clock(self, data: bytes) -> None:
        try:
            now_ns = header_stamp_ns(data, names.CLOCK)
        except MessageError as exc:
            self._reject(str(exc))
            return
        self.schedule.clock(now_ns)
        self._after_event()

    def _watch(self) -> None:
        if self.pub is None:
            return
        if self.schedule.stopped:
            # stopped (stop_time): it leaves the topic once its readers have every setpoint
            # it sent, so a controller waiting while setpoints are published hears the end
            if self.pub.wait_for_all_acked(Duration(nanoseconds=1)):
                self.destroy_publisher(self.pub)
                self.pub = None
                self.get_logger().info(f"left {names.SETPOINT}: no more setpoints")
            return
        readers = self.pub.get_subscription_count()
        if readers > self._readers:  # one more matched: what it missed, again
            self.schedule.republish()
        self._readers = readers
        if not self._listening and readers > 0:
            self._listening = True
            self._after_event()

    def _after_event(self) -> None:
        """Listen to the states while the schedule wants them: drop the subscription once
        /clock drives the schedule, take it again when /clock no longer can (the
        schedule lost this graph's time)."""
        wants = self.schedule.wants_states
        if self.state_sub is not None and not wants:
            self.destroy_subscription(self.state_sub)
            self.state_sub = None
        elif self.state_sub is None and wants and self._listening:
            self.state_sub = self.create_subscription(
                JointState,
                names.local(names.JOINT_STATES),
                self._on_raw_state,
                CONTROL_QOS,
                raw=True,
            )


class _Discard:
    """A schedule's outputs that go nowhere (the warm-up's)."""

    def setpoint(self, stamp_ns: int, ref) -> None:
        pass

    def log(self, level: str, message: str) -> None:
        pass


def main(args=None) -> int:
    return run_nodes([TrajectoryNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
