"""The trajectory node: publishes /arm/setpoint one control period ahead.

On the first state (t_0) it starts the trajectory from the measured pose (joint
angles from /joint_states, theta = sum(q), x and y from /arm/ee_pose) when
``start_from_measured`` is set, and publishes the setpoint for t_0.  From then
on it keeps the setpoints of the next ``lookahead`` periods published (dt
learned from the state stamps), in bursts of half that, so in lockstep the
setpoint a controller needs is there before the state it answers: the
trajectory is off the critical path.
"""

from __future__ import annotations

from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from arm_control.goals import GoalError, plan_to_goal
from arm_control.node_params import TRAJECTORY
from arm_control.setpoints import SetpointGenerator, measured_start
from arm_msgs_py import names
from arm_msgs_py.convert import SetpointFiller
from arm_msgs_py.parse import (
    MessageError,
    header_stamp_ns,
    parse_joint_state,
    parse_pose,
    time_to_ns,
)
from arm_msgs_py.ros_params import declare_specs
from arm_msgs_py.ros_qos import CLOCK_QOS, CONTROL_QOS, TOPIC_QOS
from arm_msgs_py.spin import RejectLog, run_nodes
from arm_sim.world import Obstacles

__all__ = ["CLOCK_DRIVEN_MAX_TICKS", "TrajectoryNode", "main"]

CLOCK_DRIVEN_MAX_TICKS = 100  # /clock at most this many periods apart: driven by /clock
CLOCK_DRIVEN_AFTER_STEPS = 20  # states seen (for the period) before it is driven by /clock


class TrajectoryNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("trajectory", **kwargs)
        self.reject_log = RejectLog(self.get_logger())
        self.p = declare_specs(self, TRAJECTORY.specs, self._on_params)
        self.setup = TRAJECTORY.validate(self.p)
        self.generator = SetpointGenerator(self.setup.trajectory, self.setup.start_from_measured)
        self.setup.trajectory.sample(self.setup.trajectory.t0)  # compiled now, not on the start
        self.stopped = False
        self.joint_names = names.joint_names(int(self.p["num_joints"]))
        coords = self.generator.planned.coordinates
        self.needs_pose = self.p["start_from_measured"] and any(c in ("x", "y") for c in coords)
        self.pub = self.create_publisher(JointTrajectory, names.SETPOINT, CONTROL_QOS)
        self.setpoint_out = SetpointFiller(coords)
        self.state_sub = self.create_subscription(
            JointState, names.JOINT_STATES, self._on_raw_state, CONTROL_QOS, raw=True
        )
        self.create_subscription(Clock, names.CLOCK, self._on_raw_clock, CLOCK_QOS, raw=True)
        self.clock_driven = False
        self.last_clock_ns: int | None = None
        self.clock_interval: int | None = None
        self.dt_ns: int | None = None  # the control period (the smallest state step seen)
        self.steps_seen = 0
        self.pose_sub = None
        if self.needs_pose:
            self.pose_sub = self.create_subscription(
                PoseStamped, names.EE_POSE, self._on_pose, CONTROL_QOS
            )
        self.create_subscription(PointStamped, names.GOAL, self._on_goal, TOPIC_QOS[names.GOAL])
        self.goals_taken = 0
        self.poses: dict[int, tuple[float, float]] = {}
        self.first_state = None  # (stamp_ns, q) waiting for its pose
        self.prev_ns: int | None = None
        self.published_ns = -1
        self.rejected = 0
        self.get_logger().info(
            f"{self.p['kind']} trajectory of {list(coords)} over {self.generator.planned.times.tolist()} s"
        )

    def _on_params(self, changes: dict) -> None:
        if self.generator.started and set(changes) <= {"goal_speed"}:
            merged = {**self.p, **changes}
            TRAJECTORY.validate(merged)  # raises with the reason
            self.p = merged
            return
        if self.generator.started:
            raise ValueError(
                "the trajectory is running; its parameters (but goal_speed) can change before "
                "it starts only"
            )
        merged = {**self.p, **changes}
        setup = TRAJECTORY.validate(merged)  # raises with the reason
        self.p, self.setup = merged, setup
        self.generator = SetpointGenerator(setup.trajectory, setup.start_from_measured)

    def _on_goal(self, msg: PointStamped) -> None:
        """Re-plan x, y to the point from the last setpoint published
        (:func:`arm_control.goals.plan_to_goal`); a goal that cannot be taken is logged
        with the reason and changes nothing."""
        x, y = float(msg.point.x), float(msg.point.y)
        try:
            if msg.header.frame_id not in ("", names.WORLD_FRAME):
                raise GoalError(
                    f"frame {msg.header.frame_id!r}: goals are points in {names.WORLD_FRAME!r}"
                )
            if not self.generator.started or self.dt_ns is None:
                raise GoalError("the trajectory has not started yet")
            # from the last setpoint published on: those before it stay as they are
            t = max(self.published_ns, self.prev_ns or 0) / 1e9
            new = plan_to_goal(
                self.generator.trajectory,
                t,
                (x, y),
                float(self.p["goal_speed"]),
                self.p["arm.link_lengths"],
                Obstacles.from_params(self.p),
            )
        except GoalError as exc:
            self.get_logger().warning(f"goal ({x:.3f}, {y:.3f}) rejected: {exc}")
            return
        self.generator.trajectory = new
        self.goals_taken += 1
        self.get_logger().info(
            f"goal ({x:.3f}, {y:.3f}) m: x, y re-planned from t = {t:.3f} s, "
            f"there at t = {new.tf:.3f} s"
        )

    def _publish(self, stamp_ns: int) -> None:
        if stamp_ns <= self.published_ns or self.stopped:
            return
        t = stamp_ns / 1e9
        if not self.setup.publishes_at(t):
            self.stopped = True
            self.get_logger().warning(
                f"stop_time {self.setup.stop_time:g} s: publishing no more setpoints"
            )
            return
        self.pub.publish(self.setpoint_out.fill(stamp_ns, self.generator.sample(t)))
        self.published_ns = stamp_ns

    def _on_pose(self, msg: PoseStamped) -> None:
        if self.generator.started:
            return
        try:
            stamp_ns, _, x, y = parse_pose(msg)
        except MessageError as exc:
            self.rejected += 1
            self.reject_log(str(exc))
            return
        self.poses[stamp_ns] = (x, y)
        self._try_start()

    def _try_start(self) -> None:
        if self.first_state is None:
            return
        stamp_ns, q = self.first_state
        xy = (0.0, 0.0)
        if self.needs_pose:
            if stamp_ns not in self.poses:
                return
            xy = self.poses[stamp_ns]
        self.generator.start(measured_start(q, xy))
        self.poses.clear()
        if self.pose_sub is not None:  # needed for the start only
            self.destroy_subscription(self.pose_sub)
            self.pose_sub = None
        self.first_state = None
        self.get_logger().info(f"started at t = {stamp_ns / 1e9:.6f} s from the measured state")
        self._publish(stamp_ns)

    def _on_raw_state(self, data: bytes) -> None:
        if not self.generator.started:  # the start needs the joint angles
            self._on_state(deserialize_message(data, JointState))
            return
        try:
            stamp_ns = header_stamp_ns(data)
        except MessageError as exc:
            self.rejected += 1
            self.reject_log(str(exc))
            return
        self._advance(stamp_ns)

    def _on_state(self, msg: JointState) -> None:
        try:
            _, q, _, _ = parse_joint_state(msg, self.joint_names)
        except MessageError as exc:
            self.rejected += 1
            self.reject_log(str(exc))
            return
        stamp_ns = time_to_ns(msg.header.stamp)
        if not self.generator.started:
            if self.first_state is None:
                self.first_state = (stamp_ns, q)
            self._note_period(stamp_ns)
            self._try_start()
            return
        self._advance(stamp_ns)

    def _on_raw_clock(self, data: bytes) -> None:
        try:
            now_ns = header_stamp_ns(data, names.CLOCK)
        except MessageError as exc:
            self.rejected += 1
            self.reject_log(str(exc))
            return
        last, self.last_clock_ns = self.last_clock_ns, now_ns
        dt = self.dt_ns
        if not self.generator.started or dt is None or last is None or now_ns <= last:
            return
        if not self.clock_driven and self.steps_seen < CLOCK_DRIVEN_AFTER_STEPS:
            return  # the period is not yet known well enough
        # periods between /clock messages: the smallest seen (a /clock this node was too
        # busy to take is no reason to publish further ahead, which would make it busier)
        seen = -(-(now_ns - last) // dt)
        interval = self.clock_interval = min(self.clock_interval or seen, seen)
        if not self.clock_driven:
            if interval > CLOCK_DRIVEN_MAX_TICKS:
                return  # too far apart to run on: the states drive it
            self.clock_driven = True
            self.destroy_subscription(self.state_sub)
            self.state_sub = None
            self.get_logger().info(
                f"/clock every {interval} periods of {dt / 1e6:g} ms: topping setpoints up on "
                "/clock from now on"
            )
        ahead = max(int(self.p["lookahead"]), 2 * interval)
        k = max(now_ns, self.published_ns + dt)
        while k <= now_ns + dt * ahead and not self.stopped:
            self._publish(k)
            k += dt

    def _note_period(self, stamp_ns: int) -> None:
        """Learn the control period: the smallest step between consecutive states (a
        state dropped or delayed only makes a step longer).  When it shrinks, the
        setpoints are republished on the finer grid from this state on."""
        if self.prev_ns is not None and stamp_ns > self.prev_ns:
            step = stamp_ns - self.prev_ns
            self.steps_seen += 1
            if self.dt_ns is None or step < self.dt_ns:
                self.dt_ns = step
                self.published_ns = min(self.published_ns, stamp_ns - 1)
        self.prev_ns = stamp_ns

    def _advance(self, stamp_ns: int) -> None:
        """Keep the setpoints of the next ``lookahead`` periods published."""
        self._note_period(stamp_ns)
        dt_ns = self.dt_ns
        if dt_ns is not None:
            ahead = int(self.p["lookahead"])
            if self.published_ns < stamp_ns + dt_ns * max(1, ahead // 2):
                k = stamp_ns if self.published_ns < stamp_ns else self.published_ns + dt_ns
                while k <= stamp_ns + dt_ns * ahead:
                    self._publish(k)
                    k += dt_ns


def main(args=None) -> int:
    return run_nodes([TrajectoryNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
