"""A whole trajectory sent into a running graph, as a joint_trajectory_controller user
sends one: ``trajectory_msgs/JointTrajectory`` on /arm/joint_trajectory, three points.
The recorded setpoints pass through every point at its time to 1e-9, the arm follows
them to the last, and a refused one says why and changes nothing."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from arm_control.bagdata import read_bag

from rosgraph import FIXTURES, Proc, ros_env, stop_all, wait_for_clock

pytestmark = pytest.mark.ros

Q2 = FIXTURES / "q2_joint_space.yaml"
POINTS = [(0.4, [0.3, -0.2, 0.4]), (0.9, [0.8, 0.1, -0.3]), (1.5, [0.6, 0.5, 0.0])]


def trajectory(names, points):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory(joint_names=list(names))
    for tfs, pos in points:
        ns = int(round(tfs * 1e9))
        msg.points.append(
            JointTrajectoryPoint(
                positions=pos, time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)
            )
        )
    return msg


def test_a_joint_trajectory_of_three_points_is_followed_in_the_graph(tmp_path, ros_node):
    from trajectory_msgs.msg import JointTrajectory

    from arm_msgs_py import names
    from arm_msgs_py.ros_qos import TOPIC_QOS

    bag = tmp_path / "bag"
    run = Proc(
        "ros2", "run", "arm_bringup", "bringup", str(Q2), "--separate", "--duration", "8",
        "--record", str(bag),
        log=tmp_path / "bringup.log", env=ros_env(),
    )  # fmt: skip
    pub = ros_node.create_publisher(
        JointTrajectory, names.JOINT_TRAJECTORY, TOPIC_QOS[names.JOINT_TRAJECTORY]
    )
    try:
        assert wait_for_clock(ros_node, 0.3, timeout=120.0), run.text()[-3000:]
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
            time.sleep(0.05)  # the trajectory node and the recorder
        # lockstep runs as fast as the machine: both at once, the typo refused first
        pub.publish(trajectory(["joint1", "jiont2", "joint3"], POINTS))
        pub.publish(trajectory(["joint1", "joint2", "joint3"], POINTS))
        assert run.wait_for("3 point(s) of ['joint1', 'joint2', 'joint3'] taken", 30.0)
        assert run.p.wait(timeout=240) == 0, run.text()[-3000:]
    finally:
        stop_all(run)
    text = run.text()
    assert "rejected: unknown name(s) ['jiont2']; did you mean 'joint2'?" in text
    t_r = float(re.search(r"taken: re-planned from t = (\S+) s", text).group(1))
    assert t_r + POINTS[-1][0] < 7.0, t_r  # the last point inside the run, with time to settle
    data = read_bag(bag)
    stamps = np.round(data.t * 1e9).astype(np.int64)
    for tfs, pos in POINTS:  # the setpoints pass each point at its time
        k = int(np.flatnonzero(stamps == int(round((t_r + tfs) * 1e9)))[0])
        got = [data.setpoint[c][k, 0] for c in ("joint1", "joint2", "joint3")]
        np.testing.assert_allclose(got, pos, atol=1e-9)
    # the joint-space controller follows them: at rest on the last point by the end
    np.testing.assert_allclose(data.q[-1], POINTS[-1][1], atol=2e-2)
