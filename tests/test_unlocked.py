"""The loop's publishers write with the interpreter lock released (arm_msgs_py.unlocked):
the bytes on the wire must be those rclpy's own ``publish`` sends, for every type they
take, and a bag reader must read them."""

from __future__ import annotations

import os
import time

import pytest

from rosgraph import domain_id

pytestmark = pytest.mark.ros


def _messages():
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import Marker, MarkerArray

    state = JointState(name=["joint1", "joint2", "joint3"], position=[1.0, -2.0, 0.5])
    state.velocity, state.effort = [0.1, 0.2, 0.3], [4.0, 5.0, 6.0]
    state.header.frame_id = "ab12cd34/simulator"
    state.header.stamp.sec, state.header.stamp.nanosec = 3, 1_000_000
    command = JointState(name=["joint1", "joint2"], effort=[4.0, -5.0])  # position empty
    command.header.frame_id = "ab12cd34/controller.ef56"
    empty = JointState()
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = 7, 5
    pose = PoseStamped()
    pose.header.frame_id, pose.pose.position.x, pose.pose.orientation.w = "world", 1.5, 1.0
    wrench = WrenchStamped()
    wrench.header.frame_id, wrench.wrench.force.y = "link3", -2.0
    markers = MarkerArray(markers=[Marker(ns="path", id=1, type=4, text="x")])
    return [state, command, empty, clock, pose, wrench, markers]


def test_unlocked_publishers_send_what_publish_sends(tmp_path):
    os.environ["ROS_DOMAIN_ID"] = str(domain_id())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from rosbags.typesys import Stores, get_typestore

    from arm_msgs_py.unlocked import UnlockedPublisher

    rclpy.init()
    node = rclpy.create_node("unlocked_test")
    try:
        got: dict[str, bytes] = {}
        cases = []
        for i, msg in enumerate(_messages()):
            t = type(msg)
            typed = node.create_publisher(t, f"/typed{i}", 10)
            raw = UnlockedPublisher(node.create_publisher(t, f"/raw{i}", 10))
            for name in (f"/typed{i}", f"/raw{i}"):
                node.create_subscription(
                    t, name, lambda d, name=name: got.setdefault(name, d), 10, raw=True
                )
            cases.append((i, msg, typed, raw))
        deadline = time.monotonic() + 20.0
        while len(got) < 2 * len(cases) and time.monotonic() < deadline:
            for _, msg, typed, raw in cases:
                typed.publish(msg)
                raw.publish(msg)
            rclpy.spin_once(node, timeout_sec=0.05)
        store = get_typestore(Stores.ROS2_JAZZY)
        for i, msg, _, _ in cases:
            t = type(msg)
            kind = f"{t.__module__.split('.')[0]}/msg/{t.__name__}"
            assert got[f"/raw{i}"] == got[f"/typed{i}"], kind
            store.deserialize_cdr(got[f"/raw{i}"], kind)  # a bag reader reads it
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_an_unlocked_publisher_refuses_a_type_it_cannot_serialize_exactly():
    import rclpy
    from rosgraph_msgs.msg import Clock
    from trajectory_msgs.msg import JointTrajectory

    from arm_msgs_py.unlocked import UnlockedPublisher

    rclpy.init()
    node = rclpy.create_node("unlocked_refuse")
    try:
        with pytest.raises(ValueError, match="JointTrajectory has no exact serializer"):
            UnlockedPublisher(node.create_publisher(JointTrajectory, "/setpoint", 10))
        pub = UnlockedPublisher(node.create_publisher(Clock, "/c", 1))
        with pytest.raises(TypeError, match="expected Clock or bytes"):
            pub.publish("not a message")
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_a_failed_unlocked_publish_says_rcls_reason_and_clears_its_error():
    import ctypes

    import rclpy
    from rclpy.context import Context
    from rosgraph_msgs.msg import Clock

    from arm_msgs_py.unlocked import UnlockedPublisher, rcl_library

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("unlocked_fails", context=context)
    pub = UnlockedPublisher(node.create_publisher(Clock, "/c", 1))
    pub.publish(Clock())
    context.try_shutdown()  # the publisher's context is no longer valid: rcl refuses
    try:
        with pytest.raises(RuntimeError, match=r"/c: rcl_publish_serialized_message failed"):
            pub.publish(Clock())
        rcutils = ctypes.CDLL(rcl_library("librcutils.so"))
        rcutils.rcutils_error_is_set.restype = ctypes.c_bool
        assert not rcutils.rcutils_error_is_set()  # cleared, as rclpy clears its own
    finally:
        node.destroy_node()
