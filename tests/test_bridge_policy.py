"""What a Foxglove client may do through the bridge (arm_sim.bridge_policy), without ROS."""

from __future__ import annotations

from arm_sim.bridge_policy import ClientPolicy


def policy(**kw) -> ClientPolicy:
    args = {
        "capabilities": ["client_publish", "parameters", "time"],
        "client_topics": ["/arm/goal"],
        "writable": ["controller.*", "trajectory.goal_speed"],
        "max_bytes": 100,
        "rate": 2.0,
    } | kw
    return ClientPolicy(**args)


def test_a_client_publishes_only_on_its_topics_and_only_if_it_may_publish():
    assert policy().channel_refusal("/arm/goal") is None
    assert "client_topics" in policy().channel_refusal("/arm/joint_commands")
    viewer = policy(capabilities=["time"])
    assert "read-only viewer" in viewer.channel_refusal("/arm/goal")


def test_messages_pass_in_bursts_of_a_seconds_worth_then_at_the_rate():
    p, key = policy(), (1, 7)
    assert p.message_drop(key, 10, 0.0) is None
    assert p.message_drop(key, 10, 0.0) is None  # the burst: 2
    assert "max_client_rate" in p.message_drop(key, 10, 0.0)
    assert "max_client_rate" in p.message_drop(key, 10, 0.25)  # half a token
    assert p.message_drop(key, 10, 0.5) is None  # one token after 0.5 s at 2/s
    assert p.message_drop((2, 7), 10, 0.5) is None  # another channel: its own bucket
    assert "101 bytes" in p.message_drop((3, 1), 101, 0.0)  # too big, whatever the rate


def test_a_forgotten_channel_starts_with_a_full_bucket():
    p, key = policy(rate=1.0), (1, 1)
    assert p.message_drop(key, 1, 0.0) is None
    assert p.message_drop(key, 1, 0.0) is not None
    p.forget(key)
    assert p.message_drop(key, 1, 0.0) is None


def test_parameters_are_writable_only_where_a_pattern_and_the_capability_allow():
    p = policy()
    assert p.parameter_refusal("controller.kp") is None
    assert p.parameter_refusal("trajectory.goal_speed") is None
    assert "read-only" in p.parameter_refusal("trajectory.kind")
    assert "read-only" in p.parameter_refusal("simulator.mode")
    assert "read-only" in policy(capabilities=["time"]).parameter_refusal("controller.kp")


def test_a_new_channels_messages_wait_for_its_first_ros_subscriber():
    """A goal clicked the moment the channel is advertised is kept until the ROS
    publisher has matched a subscriber (then all go, in order), or the grace is over;
    at most ``depth`` are kept, the newest; a channel once matched holds nothing."""
    from arm_sim.bridge_policy import HoldBack

    hb = HoldBack(grace=5.0, depth=3)
    key = (1, 7)
    hb.opened(key, now=100.0)
    assert hb.offer(key, b"a", matched=False, now=100.1) == []
    assert hb.offer(key, b"b", matched=False, now=100.2) == []
    assert hb.waiting() == [key]
    assert hb.due(key, matched=False, now=101.0) == []
    assert hb.due(key, matched=True, now=101.0) == [b"a", b"b"]
    assert hb.waiting() == []
    assert hb.offer(key, b"c", matched=False, now=101.1) == [b"c"]  # once matched: at once
    late = (2, 1)
    hb.opened(late, now=200.0)
    for d in (b"1", b"2", b"3", b"4"):
        assert hb.offer(late, d, matched=False, now=200.5) == []
    assert hb.due(late, matched=False, now=205.0) == [b"2", b"3", b"4"]  # grace over
    gone = (3, 3)
    hb.opened(gone, now=300.0)
    hb.offer(gone, b"x", matched=False, now=300.0)
    hb.forget(gone)
    assert hb.waiting() == []


def test_a_client_may_fetch_exactly_the_meshes_the_robot_description_names():
    from arm_sim.bridge_policy import AssetPolicy

    assets = AssetPolicy()
    assert "no robot description" in assets.refusal("package://a/b.stl")
    urdf = """<robot name="r"><link name="a"><visual><geometry>
      <mesh filename="package://pkg/meshes/a.dae"/></geometry></visual><collision><geometry>
      <mesh filename="package://pkg/meshes/a.stl" scale="1 1 1"/></geometry></collision>
      </link></robot>"""
    assert assets.describe(urdf) == 2
    assert assets.refusal("package://pkg/meshes/a.dae") is None
    assert assets.refusal("package://pkg/meshes/a.stl") is None
    assert "not a mesh" in assets.refusal("package://pkg/urdf/r.urdf")
    assert "not a mesh" in assets.refusal("file:///etc/passwd")
    assert assets.describe("not xml") == 0  # a broken description names nothing more
    # a second robot's description (another simulator on the graph) adds its own
    assert assets.describe('<robot name="p"><link name="l"/></robot>') == 0
    assert assets.refusal("package://pkg/meshes/a.dae") is None


def test_namespaces_shown_select_topics_nodes_and_the_client_topics_in_them():
    every = policy()
    assert every.shows("/left/joint_states") and every.shows("/joint_states")
    left = policy(namespaces=["/left"])
    assert left.shows("/left/joint_states") and left.shows("/left")
    assert not left.shows("/leftover/joint_states") and not left.shows("/joint_states")
    # a client topic is one of client_topics in the root or in a namespace shown
    assert every.channel_refusal("/left/arm/goal") is None
    assert left.channel_refusal("/left/arm/goal") is None
    assert "client_topics" in left.channel_refusal("/right/arm/goal")
    assert "client_topics" in every.channel_refusal("/left/arm/joint_commands")
    assert "client_topics" in every.channel_refusal("/9/arm/goal")  # not a namespace
    assert "client_topics" in every.channel_refusal("x/arm/goal")


def test_a_namespaced_nodes_parameters_are_writable_as_the_nodes_are():
    p = policy()
    assert p.parameter_refusal("left/controller.kp") is None
    assert p.parameter_refusal("lab/left/trajectory.goal_speed") is None
    assert "read-only" in p.parameter_refusal("left/simulator.mode")


def test_the_bridge_reads_only_latched_state_reliably():
    """The loop's topics are offered transient local (for a recorder that matched late),
    but a viewer drained at its max_rate reads them best effort: as a reliable reader it
    was repaired in bursts that overflowed its port again, a storm that never ended."""
    from arm_msgs_py import names
    from arm_msgs_py.qos import TOPIC_QOS, viewer_reads_latched

    for topic in (names.JOINT_STATES, names.SETPOINT, names.COMMANDS, names.TASK_ERRORS):
        assert TOPIC_QOS[topic].durability == "transient_local"
        assert not viewer_reads_latched(topic, True)
        assert not viewer_reads_latched("/left" + topic, True)  # in a namespace too
    for topic in (names.CONFIGURATION, names.ROBOT_DESCRIPTION):
        assert viewer_reads_latched(topic, True) and viewer_reads_latched("/right" + topic, True)
        assert not viewer_reads_latched(topic, False)  # it would match no volatile writer
    assert viewer_reads_latched("/tf_static", True) and not viewer_reads_latched("/tf", False)
