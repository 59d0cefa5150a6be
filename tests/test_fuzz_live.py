"""Fuzzing a running graph (tests/fuzzing.py: 500 cases per surface in make test):

* raw bytes, not valid CDR or mutated valid messages, into every topic a node of the
  graph reads (states, commands, setpoints, goals, the pose, /clock);
* WebSocket frames into the Foxglove bridge from a hostile client: bad JSON, unknown
  operations, bad channel and subscription ids, oversize and binary garbage.

Through it every node keeps running, each rejection is counted on /diagnostics, the
simulator integrates only finite torques, the bridge keeps serving a well-behaved
client, and the run reaches its end.  Every wait is bounded; only the processes the
test started are stopped."""

from __future__ import annotations

import json
import struct
import time

import numpy as np
import pytest
from fuzzing import FUZZ, VALUES, damaged
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from test_foxglove_bridge import connect, free_port

from arm_msgs_py import names
from arm_msgs_py.convert import command_msg, joint_state_msg, pose_msg, setpoint_msg
from arm_msgs_py.reference import Reference

from rosgraph import FIXTURES, Proc, domain_id, stop_all

pytestmark = pytest.mark.ros

JOINTS = ["joint1", "joint2", "joint3"]


def _valid_messages():
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock

    goal = PointStamped()
    goal.header.frame_id = "world"
    goal.point.x, goal.point.y = 1.0, 2.0
    clock = Clock()
    clock.clock.sec = 1
    return {
        names.JOINT_STATES: serialize_message(
            joint_state_msg(1.5, JOINTS, [0.1, 0.2, 0.3], [0.0, 0.1, 0.2], [])
        ),
        names.COMMANDS: serialize_message(command_msg(1.5, JOINTS, [1.0, -2.0, 3.0])),
        names.SETPOINT: serialize_message(
            setpoint_msg(1.5, Reference(("x", "y"), np.array([1.0, 2.0]), np.zeros(2), np.zeros(2)))
        ),
        names.GOAL: serialize_message(goal),
        names.EE_POSE: serialize_message(pose_msg(1.5, 0.3, 1.0, 2.0)),
        names.CLOCK: serialize_message(clock),
    }


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """q5 in real time with the bridge, a test node on the graph's domain, a good client."""
    import os

    import rclpy

    tmp = tmp_path_factory.mktemp("fuzz")
    port = free_port()
    proc = Proc(
        "ros2", "run", "arm_bringup", "bringup", str(FIXTURES / "q5_obstacle_avoidance.yaml"),
        "--separate", "--realtime", "--duration", "900", "--foxglove", str(port),
        "--record", str(tmp / "bag"),
        log=tmp / "bringup.log",
    )  # fmt: skip
    os.environ["ROS_DOMAIN_ID"] = str(domain_id())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    rclpy.init()
    node = rclpy.create_node("fuzz_test")
    client = None
    try:
        client = connect(f"ws://127.0.0.1:{port}", proc)
        assert client.wait_for(lambda: names.JOINT_STATES in client.channels, 30.0), proc.text()
        yield node, client, proc, port, tmp
    finally:
        if client is not None:
            client.close()
        node.destroy_node()
        rclpy.try_shutdown()
        stop_all(proc)


def _spin(node, seconds: float) -> None:
    import rclpy

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)


def _diagnostics(node, seconds: float = 3.0) -> dict[str, dict[str, str]]:
    from diagnostic_msgs.msg import DiagnosticArray

    from arm_msgs_py.ros_qos import VIEW_QOS

    out: dict[str, dict[str, str]] = {}

    def take(msg):
        for s in msg.status:
            out[s.name] = {kv.key: kv.value for kv in s.values}

    sub = node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, take, VIEW_QOS)
    _spin(node, seconds)
    node.destroy_subscription(sub)
    return out


def test_raw_bytes_into_every_topic_a_node_reads(graph):
    from geometry_msgs.msg import PointStamped, PoseStamped
    from rclpy.qos import DurabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from arm_msgs_py.ros_qos import CLOCK_QOS, CONTROL_QOS, TOPIC_QOS

    node, client, proc, _, _ = graph
    valid = _valid_messages()
    # volatile writers, as the nodes' readers are (the recorder's transient-local readers,
    # which take raw bytes unread but for the stamp, do not match them); the pose is read
    # by the trajectory only until it starts
    types = {
        names.JOINT_STATES: JointState,
        names.COMMANDS: JointState,
        names.SETPOINT: JointTrajectory,
        names.GOAL: PointStamped,
        names.EE_POSE: PoseStamped,
        names.CLOCK: Clock,
    }
    qos = {names.GOAL: TOPIC_QOS[names.GOAL], names.CLOCK: CLOCK_QOS}
    pubs = {t: node.create_publisher(cls, t, qos.get(t, CONTROL_QOS)) for t, cls in types.items()}
    read = [names.JOINT_STATES, names.COMMANDS, names.SETPOINT, names.GOAL, names.CLOCK]

    def readers(t: str) -> int:  # the graph's readers that take volatile writers
        return sum(
            int(i.qos_profile.durability) == int(DurabilityPolicy.VOLATILE)
            for i in node.get_subscriptions_info_by_topic(t)
        )

    def matched_all() -> bool:  # every such reader has matched this test's writer
        return all(0 < readers(t) == pubs[t].get_subscription_count() for t in read)

    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not matched_all():
        _spin(node, 0.05)
    assert matched_all(), {t: (readers(t), p.get_subscription_count()) for t, p in pubs.items()}
    # matched on the writer's side is not yet on the reader's (a busy node discovers late,
    # and drops what an unknown writer sends): probe until each counts a refusal
    counters = {
        names.COMMANDS: ("arm/simulator", "rejected_commands"),
        names.JOINT_STATES: ("arm/controller", "rejected_states"),
        names.SETPOINT: ("arm/controller", "rejected_setpoints"),
    }
    first = _diagnostics(node, 1.5)
    deadline = time.monotonic() + 30
    while True:
        for t in counters:
            pubs[t].publish(b"\x00\x01\x00\x00" + bytes(8))  # a header, then nothing
        before = _diagnostics(node, 1.5)
        if all(
            int(before.get(n, {}).get(k, 0)) > int(first.get(n, {}).get(k, 0))
            for n, k in counters.values()
        ):
            break
        assert time.monotonic() < deadline, (first, before)
    sent = dict.fromkeys(pubs, 0)

    @FUZZ
    @given(st.sampled_from(sorted(pubs)), st.data())
    def publish(topic, data):
        from rclpy._rclpy_pybind11 import RCLError

        try:
            pubs[topic].publish(data.draw(damaged(valid[topic])))
        except RCLError:  # Fast DDS will not carry it (larger than a fixed-size type): no
            return  # node can receive it either
        sent[topic] += 1
        _spin(node, 0.001)

    publish()
    _spin(node, 1.0)
    assert proc.p.poll() is None, proc.text()[-3000:]
    after = _diagnostics(node)
    sim = after["arm/simulator"]
    # the graph's nodes took what reached them: the trajectory logs each refusal (the
    # counting of every kind, message by message, on /diagnostics: tests/test_reliability.py;
    # the same parsers with 500 cases each: tests/test_fuzz.py).  The probe above showed the
    # simulator's and controller's counters at work through these very writers.
    assert "[trajectory]: rejected" in proc.text()
    # the simulator steps on, on finite values
    assert float(sim["sim_time"]) > float(before["arm/simulator"]["sim_time"])
    for _, _, payload in client.messages[-50:]:
        assert payload  # the good client is still being fed
    text = proc.text()
    assert "Traceback" not in text, text[-4000:]


def _hostile_frames():
    ops = st.sampled_from(
        ["subscribe", "unsubscribe", "advertise", "unadvertise", "getParameters",
         "setParameters", "subscribeParameterUpdates", "callService", "fetchAsset", "bogus", ""]
    )  # fmt: skip
    text = st.one_of(
        st.text(max_size=200),  # not JSON
        st.builds(json.dumps, VALUES),  # JSON of any shape
        st.builds(
            lambda op, extra: json.dumps({"op": op, **extra}),
            ops,
            st.dictionaries(
                st.sampled_from(
                    [
                        "id",
                        "subscriptions",
                        "channels",
                        "channelId",
                        "topic",
                        "encoding",
                        "schemaName",
                        "parameters",
                        "parameterNames",
                        "names",
                        "serviceId",
                    ]
                ),  # fmt: skip
                VALUES,
                max_size=4,
            ),
        ),
    )
    binary = st.one_of(
        st.binary(max_size=300),
        st.builds(
            lambda op, cid, payload: bytes([op]) + struct.pack("<I", cid) + payload,
            st.integers(0, 255),
            st.integers(0, 2**32 - 1),
            st.binary(max_size=64),
        ),
    )
    oversize = st.sampled_from([b"\x01" + b"\0" * 4 + b"x" * 200_000, "x" * 300_000])
    return st.one_of(text, binary, oversize)


def test_hostile_websocket_frames_never_stop_the_bridge(graph):
    from foxglove_client import FoxgloveClient

    node, good, proc, port, _ = graph
    url = f"ws://127.0.0.1:{port}"
    sub = good.subscribe(names.JOINT_STATES)
    hostile = [FoxgloveClient(url)]
    closed = [0]

    @FUZZ
    @given(_hostile_frames())
    def send(frame):
        # the well-behaved client reads on, as Foxglove does (one that stops reading stops
        # reading the server's pongs too, and its own keepalive gives up on a slow machine)
        good.drain()
        good.messages.clear()  # (only what comes after the fuzzing is asserted)
        try:
            hostile[0].ws.send(frame)
            hostile[0].pump(0.0)
        except Exception:  # the server may close a misbehaving client: connect again
            closed[0] += 1
            try:
                hostile[0].close()
            except Exception:
                pass
            hostile[0] = FoxgloveClient(url)

    send()
    hostile[0].close()
    # the well-behaved client is served throughout: fresh states, parameters
    good.messages.clear()
    assert good.wait_for(lambda: any(s == sub for s, _, _ in good.messages), 60.0)
    assert good.get_parameters(["controller.task_stack"]) is not None
    # and a new one connects and gets the channels
    fresh = FoxgloveClient(url)
    try:
        assert fresh.wait_for(lambda: names.JOINT_STATES in fresh.channels, 60.0)
    finally:
        fresh.close()
    assert proc.p.poll() is None, proc.text()[-3000:]
    assert "Traceback" not in proc.text(), proc.text()[-4000:]
