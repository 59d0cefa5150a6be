"""The Foxglove bridge with a running graph, seen by a WebSocket client that speaks the
Foxglove protocol with the subprotocol the Foxglove app uses (``foxglove.sdk.v1``):
channels and schemas (parsed by @foxglove/rosmsg), live frames (decoded by
@foxglove/rosmsg2-serialization, and byte-identical to what ROS delivers), the server
time, a stack switch and a rejected value from the client, and a goal published by
the client and reached by the arm.  Every wait is bounded; the graph has its own
ROS_DOMAIN_ID and only its own processes are stopped."""

from __future__ import annotations

import base64
import json
import math
import re
import subprocess
import threading
import time

import pytest

from arm_msgs_py.names import TOPIC_TYPES

from foxglove_client import FoxgloveClient
from rosgraph import FIXTURES, ROOT, Proc, free_port, ros_env, stop_all

pytestmark = pytest.mark.ros

DECODER = ROOT / "tools" / "foxglove-check" / "decode-live.mjs"


def connect(url: str, proc: Proc, timeout: float = 60.0) -> FoxgloveClient:
    deadline = time.monotonic() + timeout
    while True:
        try:
            return FoxgloveClient(url)
        except OSError:
            if time.monotonic() > deadline or proc.p.poll() is not None:
                raise
            time.sleep(0.2)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """q5 in real time for up to 120 s of sim time, with the bridge, and a client."""
    tmp = tmp_path_factory.mktemp("foxglove")
    port = free_port()
    proc = Proc(
        "ros2", "run", "arm_bringup", "bringup",
        str(FIXTURES / "q5_obstacle_avoidance.yaml"),
        "--separate", "--realtime", "--duration", "120", "--foxglove", str(port),
        log=tmp / "bringup.log",
    )  # fmt: skip
    client = None
    try:
        client = connect(f"ws://127.0.0.1:{port}", proc)
        assert client.wait_for(lambda: set(TOPIC_TYPES) <= set(client.channels), 30.0), (
            sorted(client.channels),
            proc.text()[-3000:],
        )
        yield client, proc, tmp
    finally:
        if client is not None:
            client.close()
        stop_all(proc)


def decode(tmp, client, messages):
    session = {
        "channels": {
            t: {k: ch.get(k) for k in ("schemaName", "schemaEncoding", "schema", "encoding")}
            for t, ch in client.channels.items()
        },
        "messages": [{"topic": t, "data": base64.b64encode(d).decode()} for t, d in messages],
    }
    path = tmp / f"session_{time.monotonic_ns()}.json"
    path.write_text(json.dumps(session))
    res = subprocess.run(
        ["node", str(DECODER), str(path)], capture_output=True, text=True, timeout=120
    )
    out = json.loads(res.stdout)
    assert res.returncode == 0, out["errors"]
    return out


def test_every_topic_is_a_cdr_channel_with_its_ros2msg_schema(live):
    client, _, tmp = live
    info = client.server_info
    assert {"clientPublish", "parameters", "time"} <= set(info["capabilities"])
    for topic, msgtype in TOPIC_TYPES.items():
        ch = client.channels[topic]
        assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == (
            "cdr",
            msgtype,
            "ros2msg",
        ), topic
    out = decode(tmp, client, [])  # every schema parses with @foxglove/rosmsg
    assert "header" in out["channels"]["/joint_states"]["fields"]
    assert "clock" in out["channels"]["/clock"]["fields"]


def test_live_frames_decode_carry_sim_time_and_are_the_bytes_ros_delivers(live, monkeypatch):
    """Frames decode with Foxglove's deserializer, come at the bridge's max_rate (100 Hz),
    their log time is the header stamp, the server time follows /clock, and each payload
    equals, byte for byte, what a plain rclpy subscription receives for the same stamp."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from arm_msgs_py.cdr import header_stamp_ns

    client, _, tmp = live
    for k, v in ros_env().items():
        monkeypatch.setenv(k, v)
    rclpy.init()
    try:
        node = rclpy.create_node("bridge_test_listener")
        direct: dict[int, bytes] = {}
        node.create_subscription(
            JointState,
            "/joint_states",
            lambda data: direct.__setitem__(header_stamp_ns(data), data),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT),
            raw=True,
        )
        deadline = time.monotonic() + 20.0  # the listener discovers the simulator
        while node.count_publishers("/joint_states") == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.05)
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spinning = threading.Thread(target=executor.spin, daemon=True)
        spinning.start()  # the listener takes every state while the client reads
        topics = ("/joint_states", "/arm/ee_pose", "/clock", "/arm/markers")
        subs = {client.subscribe(t): t for t in topics}
        client.pump(2.0)
        time.sleep(0.2)
        executor.shutdown()
        spinning.join(5.0)
        node.destroy_node()
    finally:
        rclpy.shutdown()
    got = [(subs[s], t, d) for s, t, d in client.messages if s in subs]
    states = [(t, d) for topic, t, d in got if topic == "/joint_states"]
    for s in subs:  # the client reads on in the tests that follow: only what they ask for
        client.unsubscribe(s)
    # the newest state at most 100 times a second (max_rate) over the span of sim time the
    # frames cover: never more (frames relayed before the pump began are read in it; how
    # many fewer depends on the machine; make bench measures the rate)
    span = (states[-1][0] - states[0][0]) / 1e9 if states else 0.0
    assert 0 < len(states) <= span * 100 * 1.2 + 5, (len(states), span)
    for t, d in states:
        assert t == header_stamp_ns(d)  # log time = the message's sim time
    # the same stamps heard both ways (how many: the machine's; the best-effort listener
    # loses samples when the machine is busy), each relayed byte for byte
    common = [t for t, _ in states if t in direct]
    assert common, (len(states), len(direct))
    assert all(dict(states)[t] == direct[t] for t in common)  # relayed exactly
    assert client.times and max(client.times) >= states[0][0]  # the server time is sim time
    # a MarkerArray has no stamp: its log time is the latest sim time, never its first bytes
    marks = [t for topic, t, _ in got if topic == "/arm/markers"]
    assert marks and all(states[0][0] - 1e9 <= t <= states[-1][0] + 1e9 for t in marks)
    out = decode(tmp, client, [(topic, d) for topic, _, d in got])
    for topic in ("/joint_states", "/arm/ee_pose", "/clock"):
        assert out["channels"][topic]["decoded"] > 0, topic
    last = out["channels"]["/joint_states"]["last"]
    assert last["name"] == ["joint1", "joint2", "joint3"] and len(last["position"]) == 3
    for sub in subs:
        client.unsubscribe(sub)


def test_parameters_from_the_client_switch_the_stack_and_report_rejections(live):
    client, _, _ = live
    assert client.wait_for(
        lambda: "controller.task_stack" in {p["name"] for p in (client.get_parameters([]) or [])},
        20.0,
    )
    params = {p["name"]: p["value"] for p in client.get_parameters([])}
    assert params["controller.task_stack"] == ["obstacle", "operational", "posture"]
    assert params["simulator.control_period"] == pytest.approx(0.001)
    reply = client.set_parameters({"controller.task_stack": ["operational", "posture"]})
    assert reply == [{"name": "controller.task_stack", "value": ["operational", "posture"]}]
    reply = client.set_parameters({"controller.task_stack": ["operational", "flying"]})
    assert reply[0]["value"] == ["operational", "posture"]  # unchanged
    assert client.wait_for(lambda: any("flying" in s["message"] for s in client.statuses), 5.0)
    status = next(s for s in client.statuses if "flying" in s["message"])
    assert "unknown task" in status["message"] and status["level"] == 2
    reply = client.set_parameters({"controller.tasks.posture.kp": -3.0})
    assert reply[0]["value"] == pytest.approx(10.0)
    assert client.wait_for(lambda: any("posture.kp" in s["message"] for s in client.statuses))
    client.set_parameters({"controller.task_stack": ["obstacle", "operational", "posture"]})
    params = {p["name"]: p["value"] for p in client.get_parameters(["controller.task_stack"])}
    assert params["controller.task_stack"] == ["obstacle", "operational", "posture"]


def _serialize_point(x: float, y: float, stamp_ns: int, frame: str = "world") -> bytes:
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message

    msg = PointStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.point.x, msg.point.y = x, y
    return serialize_message(msg)


def test_a_goal_published_by_the_client_is_reached_and_a_bad_one_is_refused(live):
    """The 3D panel's clicked point, as the client sends it: the trajectory re-plans and
    the arm gets there; a point out of reach is logged with the reason and changes
    nothing."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message

    client, proc, _ = live
    channel = client.advertise("/arm/goal", "geometry_msgs/msg/PointStamped")
    sub = client.subscribe("/arm/ee_pose")

    def ee():
        poses = [d for s, _, d in client.messages if s == sub]
        if not poses:
            return None
        p = deserialize_message(poses[-1], PoseStamped).pose.position
        return p.x, p.y

    # (each wait ends with its event; the bounds are a hang's, for a machine 3x slower)
    assert client.wait_for(lambda: ee() is not None, 60.0)
    client.pump(0.5)  # the bridge has made the ROS publisher
    client.publish(channel, _serialize_point(5.0, 0.0, 0))
    assert proc.wait_for("out of reach", 60.0), proc.text()[-2000:]
    goal = (1.2, 2.3)
    client.publish(channel, _serialize_point(*goal, 0))
    assert proc.wait_for("re-planned", 60.0), proc.text()[-2000:]

    def there():
        client.messages[:] = client.messages[-50:]
        p = ee()
        return p is not None and math.hypot(p[0] - goal[0], p[1] - goal[1]) < 0.01

    assert client.wait_for(there, 90.0), ee()
    client.unsubscribe(sub)


def test_a_client_cannot_command_torques_nor_set_what_is_not_writable(live, monkeypatch):
    """The allow-lists, with their defaults: advertising /arm/joint_commands is refused
    with a status naming client_topics, and nothing the client sends there reaches ROS;
    a simulator parameter is read-only; a goal is still taken (the goal test)."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    client, proc, _ = live
    for k, v in ros_env().items():
        monkeypatch.setenv(k, v)
    rclpy.init()
    try:
        node = rclpy.create_node("allow_list_listener")
        seen = []
        node.create_subscription(
            JointState, "/arm/joint_commands", lambda m: seen.append(list(m.effort)),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
        )  # fmt: skip
        channel = client.advertise("/arm/joint_commands", "sensor_msgs/msg/JointState")
        assert client.wait_for(
            lambda: any("client_topics" in s["message"] for s in client.statuses), 10.0
        ), client.statuses
        evil = JointState()
        evil.name = ["joint1", "joint2", "joint3"]
        evil.effort = [123.0, 123.0, 123.0]
        for _ in range(20):
            client.publish(channel, serialize_message(evil))
            client.pump(0.05)
            rclpy.spin_once(node, timeout_sec=0.05)
        end = time.monotonic() + 15.0  # at least a second more, and until it hears commands
        while time.monotonic() < end and not (seen and time.monotonic() > end - 14.0):
            rclpy.spin_once(node, timeout_sec=0.05)
        assert seen, "the listener heard the controller's commands"
        assert [123.0] * 3 not in seen  # nothing from the client reached ROS
        node.destroy_node()
    finally:
        rclpy.shutdown()
    # a flood of goals (in a frame the trajectory refuses, so none is taken): dropped
    flood = client.advertise("/arm/goal", "geometry_msgs/msg/PointStamped")
    client.pump(0.5)
    for _ in range(60):
        client.publish(flood, _serialize_point(1.0, 2.0, 0, frame="nowhere"))
    assert client.wait_for(
        lambda: any("max_client_rate" in s["message"] for s in client.statuses), 10.0
    ), client.statuses
    before = {p["name"]: p["value"] for p in client.get_parameters(["simulator.command_timeout"])}
    reply = client.set_parameters({"simulator.command_timeout": 30.0})
    assert reply[0]["value"] == before["simulator.command_timeout"]  # unchanged
    assert client.wait_for(
        lambda: any("writable_parameters" in s["message"] for s in client.statuses), 5.0
    )


def test_a_read_only_bridge_publishes_nothing_into_ros_and_sets_nothing(tmp_path):
    """capabilities [time]: a viewer. The server offers neither client publishing nor
    parameters; a client that tries anyway changes nothing."""
    port = free_port()
    sim = Proc(
        "ros2", "run", "arm_sim", "simulator", "--ros-args", "--params-file",
        str(FIXTURES / "q4_task_hierarchy.yaml"), "-p", "mode:=realtime",
        "-p", "wait_for_subscribers:=0", log=tmp_path / "simulator.log",
    )  # fmt: skip
    bridge = Proc(
        "ros2", "run", "arm_sim", "foxglove_bridge", "--ros-args", "-p", f"port:={port}",
        "-p", "capabilities:=[time]", log=tmp_path / "bridge.log",
    )  # fmt: skip
    client = None
    try:
        client = connect(f"ws://127.0.0.1:{port}", bridge)
        assert client.wait_for(lambda: client.server_info is not None, 10.0)
        caps = set(client.server_info.get("capabilities", []))
        assert "clientPublish" not in caps and "parameters" not in caps, caps
        assert "time" in caps
        channel = client.advertise("/arm/goal", "geometry_msgs/msg/PointStamped")
        client.publish(channel, _serialize_point(1.0, 2.0, 0))
        client.pump(1.0)
        assert "published into ROS" not in bridge.text()
    finally:
        if client is not None:
            client.close()
        stop_all(bridge, sim)


def test_the_bridge_serves_the_meshes_the_robot_description_names_and_nothing_else(tmp_path):
    """A spatial arm's URDF on /robot_description names its meshes by package:// URI; a
    client's URDF layer fetches them through the bridge (fetchAsset), byte for byte the
    files ROS resolves; a file the description does not name is refused."""
    from arm_sim.robot_files import resolve

    port = free_port()
    panda = ROOT / "config" / "scenarios" / "panda_reach.yaml"
    sim = Proc(
        "ros2", "run", "arm_sim", "simulator", "--ros-args", "--params-file", str(panda),
        "-p", "mode:=realtime", "-p", "wait_for_subscribers:=0", log=tmp_path / "simulator.log",
    )  # fmt: skip
    bridge = Proc(
        "ros2", "run", "arm_sim", "foxglove_bridge", "--ros-args", "-p", f"port:={port}",
        log=tmp_path / "bridge.log",
    )  # fmt: skip
    client = None
    mesh = "package://example-robot-data/robots/panda_description/meshes/collision/link3.stl"
    try:
        client = connect(f"ws://127.0.0.1:{port}", bridge)
        assert client.wait_for(lambda: client.server_info is not None, 10.0)
        assert "assets" in client.server_info.get("capabilities", []), client.server_info
        # the Panda's description heard (another graph's planar arm, with no meshes, may
        # be on this domain too: this module's live q5)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not re.search(
            r"[1-9]\d* mesh file\(s\) named", bridge.text()
        ):
            time.sleep(0.1)
        assert re.search(r"[1-9]\d* mesh file\(s\) named", bridge.text()), bridge.text()
        status, error, data = client.fetch_asset(mesh)
        assert status == 0, error
        assert data == resolve(mesh).read_bytes()
        urdf = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
        for uri in (urdf, "file:///etc/passwd"):
            status, error, data = client.fetch_asset(uri)
            assert status == 1 and data == b"", (uri, status, error)
        assert bridge.wait_for("asset refused", timeout=10), bridge.text()
    finally:
        if client is not None:
            client.close()
        stop_all(bridge, sim)
