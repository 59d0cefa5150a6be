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

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from arm_control.config import TRAJECTORY_PARAMS, trajectory_from_params
from arm_control.setpoints import SetpointGenerator, start_values
from arm_msgs_py import names
from arm_msgs_py.convert import MessageError, parse_joint_state, setpoint_msg, time_to_ns
from arm_msgs_py.params import declare_specs
from arm_msgs_py.qos import CONTROL_QOS
from arm_msgs_py.spin import RejectLog, run_nodes

__all__ = ["TrajectoryNode", "main"]


class TrajectoryNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("trajectory", **kwargs)
        self.reject_log = RejectLog(self.get_logger())
        self.p = declare_specs(self, TRAJECTORY_PARAMS, self._on_params)
        self.generator = SetpointGenerator(
            trajectory_from_params(self.p), self.p["start_from_measured"]
        )
        self.joint_names = names.joint_names(int(self.p["num_joints"]))
        coords = self.generator.planned.coordinates
        self.needs_pose = self.p["start_from_measured"] and any(c in ("x", "y") for c in coords)
        self.pub = self.create_publisher(JointTrajectory, names.SETPOINT, CONTROL_QOS)
        self.create_subscription(JointState, names.JOINT_STATES, self._on_state, CONTROL_QOS)
        self.pose_sub = None
        if self.needs_pose:
            self.pose_sub = self.create_subscription(
                PoseStamped, names.EE_POSE, self._on_pose, CONTROL_QOS
            )
        self.poses: dict[int, tuple[float, float]] = {}
        self.first_state = None  # (stamp_ns, q) waiting for its pose
        self.prev_ns: int | None = None
        self.published_ns = -1
        self.rejected = 0
        self.get_logger().info(
            f"{self.p['kind']} trajectory of {list(coords)} over {self.generator.planned.times.tolist()} s"
        )

    def _on_params(self, changes: dict) -> None:
        if self.generator.started:
            raise ValueError(
                "the trajectory is running; its parameters can change before it starts only"
            )
        merged = {**self.p, **changes}
        traj = trajectory_from_params(merged)  # raises with the reason
        self.p = merged
        self.generator = SetpointGenerator(traj, merged["start_from_measured"])

    def _publish(self, stamp_ns: int) -> None:
        if stamp_ns <= self.published_ns:
            return
        sp = self.generator.sample(stamp_ns / 1e9)
        self.pub.publish(setpoint_msg(stamp_ns / 1e9, sp))
        self.published_ns = stamp_ns

    def _on_pose(self, msg: PoseStamped) -> None:
        if self.generator.started:
            return
        self.poses[time_to_ns(msg.header.stamp)] = (msg.pose.position.x, msg.pose.position.y)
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
        self.generator.start(start_values(q, xy))
        self.poses.clear()
        if self.pose_sub is not None:  # needed for the start only
            self.destroy_subscription(self.pose_sub)
            self.pose_sub = None
        self.first_state = None
        self.get_logger().info(f"started at t = {stamp_ns / 1e9:.6f} s from the measured state")
        self._publish(stamp_ns)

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
                self.prev_ns = stamp_ns
            self._try_start()
            return
        if self.prev_ns is not None and stamp_ns > self.prev_ns:
            dt_ns = stamp_ns - self.prev_ns
            ahead = int(self.p["lookahead"])
            if self.published_ns < stamp_ns + dt_ns * max(1, ahead // 2):
                k = stamp_ns if self.published_ns < stamp_ns else self.published_ns + dt_ns
                while k <= stamp_ns + dt_ns * ahead:
                    self._publish(k)
                    k += dt_ns
        self.prev_ns = stamp_ns


def main(args=None) -> int:
    return run_nodes([TrajectoryNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
