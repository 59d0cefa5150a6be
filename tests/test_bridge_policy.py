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
