"""The trajectory node in this process (rclpy, the test run's domain): a reconfigure
before the start rebuilds everything derived from the parameters."""

from __future__ import annotations

import time

import numpy as np
import pytest

from rosgraph import FIXTURES, ROOT, domain_id

pytestmark = pytest.mark.ros


PANDA = ROOT / "config" / "scenarios" / "panda_reach.yaml"


@pytest.fixture(params=[FIXTURES / "q2_joint_space.yaml"])
def graph(monkeypatch, request):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from arm_control.trajectory_node import TrajectoryNode

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id()))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(args=["--ros-args", "--params-file", str(request.param)])
    traj = TrajectoryNode()
    probe = rclpy.create_node("probe")
    ex = SingleThreadedExecutor()
    ex.add_node(traj)
    ex.add_node(probe)
    try:
        yield traj, probe, ex
    finally:
        ex.shutdown()
        traj.destroy_node()
        probe.destroy_node()
        rclpy.try_shutdown()


def _spin_until(ex, cond, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not cond():
        ex.spin_once(timeout_sec=0.02)
    return cond()


def test_coordinates_changed_before_the_start_give_setpoints_of_the_new_ones(graph):
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from arm_msgs_py.ros_qos import CONTROL_QOS

    traj, probe, ex = graph
    bad = traj.set_parameters_atomically([Parameter("coordinates", value=["joint2"])])
    assert not bad.successful and "waypoints" in bad.reason  # 3 columns for 1 coordinate
    res = traj.set_parameters_atomically(
        [
            Parameter("coordinates", value=["joint2"]),
            Parameter("times", value=[0.0, 1.0]),
            Parameter("waypoints", value=[0.0, 0.8]),
        ]
    )
    assert res.successful, res.reason
    got = []
    probe.create_subscription(JointTrajectory, "/arm/setpoint", got.append, CONTROL_QOS)
    pub = probe.create_publisher(JointState, "/joint_states", CONTROL_QOS)
    assert _spin_until(
        ex, lambda: pub.get_subscription_count() > 0 and traj.pub.get_subscription_count() > 0
    )
    for k in range(3):
        msg = JointState()
        msg.header.stamp.nanosec = k * 1_000_000
        msg.name = ["joint1", "joint2", "joint3"]
        msg.position = [0.1, 0.2, 0.3]
        msg.velocity = [0.0, 0.0, 0.0]
        msg.effort = [0.0, 0.0, 0.0]
        pub.publish(msg)
        _spin_until(ex, lambda: False, timeout=0.1)
    assert _spin_until(ex, lambda: len(got) >= 3), len(got)
    first = got[0]
    assert first.header.stamp.sec == 0 and first.header.stamp.nanosec == 0
    assert list(first.joint_names) == ["joint2"]
    # from the measured joint2 (0.2 rad) towards 0.8 rad
    np.testing.assert_allclose(first.points[0].positions, [0.2])
    later = got[-1]
    assert list(later.joint_names) == ["joint2"]
    assert 0.2 < later.points[0].positions[0] < 0.8
    # once started, the coordinates cannot change
    res = traj.set_parameters_atomically([Parameter("coordinates", value=["joint1"])])
    assert not res.successful and "running" in res.reason


@pytest.mark.parametrize("graph", [PANDA], indirect=True)
def test_a_spatial_arm_starts_from_its_forward_kinematics_and_takes_a_3d_goal(graph):
    """The Panda's trajectory: its first setpoint is the hand's pose at the first state
    (the URDF's joint names in, x y z rx ry rz out); a goal on /arm/goal re-plans the
    hand's x, y, z with its orientation held, and one out of reach is refused."""
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from arm_msgs_py.ros_qos import CONTROL_QOS

    traj, probe, ex = graph
    got = []
    probe.create_subscription(JointTrajectory, "/arm/setpoint", got.append, CONTROL_QOS)
    pub = probe.create_publisher(JointState, "/joint_states", CONTROL_QOS)
    assert _spin_until(
        ex, lambda: pub.get_subscription_count() > 0 and traj.pub.get_subscription_count() > 0
    )
    q = [0.1, -0.3, 0.2, -2.2, 0.1, 2.0, 0.8]
    msg = JointState(name=[f"panda_joint{i}" for i in range(1, 8)], position=q)
    msg.velocity = [0.0] * 7
    pub.publish(msg)
    assert _spin_until(ex, lambda: len(got) >= 1), len(got)
    first = got[0]
    assert list(first.joint_names) == ["x", "y", "z", "rx", "ry", "rz"]
    X = traj.setup.arm.forward_kinematics(np.array(q))
    np.testing.assert_allclose(first.points[0].positions, X, atol=1e-12)
    msg.header.stamp.nanosec = 1_000_000  # a second state: the period is known
    pub.publish(msg)
    assert _spin_until(ex, lambda: traj.schedule.dt_ns is not None)
    goal = PointStamped()
    goal.header.frame_id = "world"
    goal.point.x, goal.point.y, goal.point.z = 3.0, 0.2, 0.3
    traj._on_goal(goal)  # as its subscription would call it
    assert traj.goals_taken == 0  # out of reach
    goal.point.x, goal.point.y, goal.point.z = 0.45, 0.15, 0.35
    traj._on_goal(goal)
    assert traj.goals_taken == 1
    planned = traj.schedule.generator.trajectory
    end = planned.sample(planned.tf).position
    np.testing.assert_allclose(end[:3], [0.45, 0.15, 0.35], atol=1e-12)
    held = planned.sample(planned.t0).position[3:]  # where the re-plan left the old path
    np.testing.assert_allclose(end[3:], held, atol=1e-9)  # the orientation held
    assert traj.schedule.started


def test_a_set_through_the_parameter_service_names_a_typo_and_a_non_finite_value(graph):
    """What ``ros2 param set /trajectory lookahed 5`` and ``... stop_time nan`` get back:
    the name with the closest declared one, and "must be finite" (a YAML ``nan`` is text)."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    traj, probe, ex = graph
    client = probe.create_client(SetParameters, "/trajectory/set_parameters")
    assert _spin_until(ex, client.service_is_ready)

    def set_one(name, value):
        if isinstance(value, str):
            v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        else:
            v = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
        future = client.call_async(
            SetParameters.Request(parameters=[ParameterMsg(name=name, value=v)])
        )
        assert _spin_until(ex, future.done)
        return future.result().results[0]

    typo = set_one("lookahed", 5)
    assert not typo.successful
    assert typo.reason == "/trajectory has no parameter 'lookahed'; did you mean 'lookahead'?"
    nan = set_one("stop_time", "nan")
    assert not nan.successful and nan.reason == "stop_time: must be finite, got 'nan'"
    assert set_one("lookahead", 5).successful
