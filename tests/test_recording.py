"""Recording: valid rosbag2/MCAP read by rosbags and by Foxglove's own parsers; clean and
killed recorders; sim-time log times."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from arm_msgs_py import names
from arm_msgs_py.names import EVENT_TOPICS, INPUT_TOPICS, TOPIC_TYPES
from arm_msgs_py.qos import TOPIC_QOS
from arm_sim.bagtools import recover

from rosgraph import (
    FIXTURES,
    ROOT,
    domain_id,
    node,
    recorder,
    scenario_node,
    spin_for,
    stop_all,
)

pytestmark = pytest.mark.ros
FOXGLOVE = ROOT / "tools" / "foxglove-check"


def read_all(path):
    """Every message of every topic deserialised with rosbags: {topic: count}."""
    counts = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if hasattr(msg, "header"):
                assert t == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return counts


def test_bag_layout_schemas_and_qos(q5_bag):
    meta = yaml.safe_load((q5_bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    assert meta["version"] == 9
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(topics) == set(TOPIC_TYPES)
    for name, entry in topics.items():
        md = entry["topic_metadata"]
        assert md["type"] == TOPIC_TYPES[name]
        assert md["serialization_format"] == "cdr"
        assert md["offered_qos_profiles"], name
    assert "arm.scenario" in meta["custom_data"]
    # ros2 bag info's "ROS Distro", and the wall-clock start beside the sim-time log times
    assert meta["ros_distro"] == "jazzy"
    recorded = datetime.fromisoformat(meta["custom_data"]["arm.recorded_at"])
    age = datetime.now(timezone.utc) - recorded
    assert timedelta(0) <= age < timedelta(hours=2), recorded
    mcaps = list(q5_bag.glob("*.mcap"))
    assert len(mcaps) == 1
    assert mcaps[0].read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_chunks_are_zstd_compressed_and_the_q5_bag_is_small(q5_bag):
    """MCAP chunk compression (zstd, as rosbag2's zstd_fast preset): every chunk is
    compressed, and the 6 s q5 run with every topic at 1 kHz stays under 4 MB."""
    from mcap.reader import make_reader

    mcap = next(q5_bag.glob("*.mcap"))
    with mcap.open("rb") as f:
        summary = make_reader(f).get_summary()
    chunks = summary.chunk_indexes
    assert chunks and {c.compression for c in chunks} == {"zstd"}
    raw = sum(c.uncompressed_size for c in chunks)
    packed = sum(c.compressed_size for c in chunks)
    assert packed < 0.4 * raw, (packed, raw)
    assert mcap.stat().st_size <= 4 * 2**20, mcap.stat().st_size


def test_the_q5_recording_draws_the_wall_and_its_safety_band(q5_bag):
    """Obstacles are world state: declared once under /** and drawn by the simulator."""
    from arm_msgs_py.parse import parse_markers
    from arm_sim.scenario import load_scenario
    from arm_sim.world import Obstacles

    world = Obstacles.from_params(
        load_scenario(ROOT / "config/scenarios/q5_obstacle_avoidance.yaml").common
    )
    with AnyReader([q5_bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/arm/markers"]
        drawn = [
            parse_markers(reader.deserialize(raw, c.msgtype))
            for c, _, raw in reader.messages(connections=conns)
        ]
    assert len(drawn) > 100
    for markers in (drawn[0], drawn[-1]):
        walls = markers["obstacles"].reshape(-1, 2, 2)
        for seg in world.segments:  # every segment's end points, as a line piece
            assert any(np.allclose(w.ravel(), seg) for w in walls), (seg, walls)
        band = markers["safety_band"]
        np.testing.assert_allclose(world.distances(band).min(axis=1), world.safety_distance)


def test_every_message_reads_back_with_rosbags_and_log_times_are_sim_time(q5_bag):
    counts = read_all(q5_bag)
    assert counts["/joint_states"] == 6001
    assert counts["/arm/joint_commands"] == 6001
    assert counts["/arm/task_errors"] == 6001
    # no goal was sent in this run, and the native engine has no contacts
    assert set(counts) == set(TOPIC_TYPES) - INPUT_TOPICS - EVENT_TOPICS
    # the bare .mcap reads too
    assert read_all(next(q5_bag.glob("*.mcap"))) == counts


def test_the_recording_has_the_loop_topics_from_the_first_tick(q5_bag):
    """Bringup's recorder lets the run start only with a publisher of every loop topic
    matched (arm_sim.recording_start): none of their first messages is missing."""
    first = {}
    with AnyReader([q5_bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, _ in reader.messages():
            first[conn.topic] = min(t, first.get(conn.topic, t))
    loop = {t for topics in names.LOOP_TOPICS.values() for t in topics}
    assert {t: first[t] for t in loop | {names.JOINT_STATES}} == dict.fromkeys(
        loop | {names.JOINT_STATES}, 0
    )


def test_the_loop_topics_are_what_the_nodes_publish(monkeypatch):
    import rclpy

    from arm_control.controller_node import ControllerNode
    from arm_control.trajectory_node import TrajectoryNode

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id()))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(args=["--ros-args", "--params-file", str(FIXTURES / "q4_task_hierarchy.yaml")])
    built = []
    try:
        for name, cls in (("controller", ControllerNode), ("trajectory", TrajectoryNode)):
            built.append(cls())
            published = {p.topic_name for p in built[-1].publishers}
            assert set(names.LOOP_TOPICS[name]) <= published, (name, published)
    finally:
        for n in built:
            n.destroy_node()
        rclpy.try_shutdown()


def test_a_recorder_holds_joint_states_back_until_the_topics_it_waits_for_are_published(
    tmp_path, ros_node
):
    """What a lockstep simulator waiting for the recorder sees: no subscriber on
    /joint_states until a controller's commands have a writer the recorder matched."""
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from arm_msgs_py.ros_qos import VIEW_QOS, profile

    rec = node(
        "arm_sim", "recorder", tmp_path / "recorder.log",
        "-p", f"output:={tmp_path / 'bag'}", "-p", "wait_for_publishers:=[/arm/joint_commands]",
    )  # fmt: skip
    states = ros_node.create_publisher(
        JointState, names.JOINT_STATES, profile(TOPIC_QOS[names.JOINT_STATES])
    )
    try:
        assert rec.wait_for("recording", timeout=60), rec.text()
        assert "/joint_states once /arm/joint_commands have a publisher" in rec.text()
        # the recorder's other readers are discovered (this writer matched its /arm/markers
        # reader), and still none on /joint_states
        markers = ros_node.create_publisher(MarkerArray, names.MARKERS, VIEW_QOS)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and markers.get_subscription_count() == 0:
            spin_for(ros_node, 0.05)
        assert markers.get_subscription_count() == 1, rec.text()
        spin_for(ros_node, 0.5)
        assert states.get_subscription_count() == 0, rec.text()
        ros_node.create_publisher(JointState, names.COMMANDS, profile(TOPIC_QOS[names.COMMANDS]))
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and states.get_subscription_count() == 0:
            spin_for(ros_node, 0.05)
        assert states.get_subscription_count() == 1, rec.text()
        assert rec.wait_for("the simulator may start", timeout=10), rec.text()
    finally:
        code = rec.stop(signal.SIGINT)
    assert code == 0, rec.text()


def test_foxglove_parsers_decode_every_message(q5_bag):
    res = subprocess.run(
        ["node", str(FOXGLOVE / "decode.mjs"), str(next(q5_bag.glob("*.mcap")))],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=FOXGLOVE,
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    out = json.loads(res.stdout)
    assert out["profile"] == "ros2"
    assert set(out["channels"]) == set(TOPIC_TYPES)
    for topic, ch in out["channels"].items():
        assert ch["encoding"] == "ros2msg" and ch["messageEncoding"] == "cdr", topic
        assert ch["decoded"] == ch["messages"], (topic, ch)
        assert ch["messages"] > 0 or topic in INPUT_TOPICS | EVENT_TOPICS, (topic, ch)
        assert ch["qos"], topic


def test_a_recorder_says_how_many_states_its_bag_misses(tmp_path, ros_node):
    """States published with a gap of 250 ticks (what a recorder that fell behind by more
    than the writers keep would miss): the bag holds the others and the recorder says
    that 250 of 500 are missing."""
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    from arm_msgs_py.ros_qos import profile

    bag = tmp_path / "bag"
    rec = recorder(tmp_path, bag)
    pub = ros_node.create_publisher(
        JointState, names.JOINT_STATES, profile(TOPIC_QOS[names.JOINT_STATES])
    )
    try:
        assert rec.wait_for("recording", timeout=60), rec.text()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and pub.get_subscription_count() == 0:
            spin_for(ros_node, 0.05)
        assert pub.get_subscription_count() == 1, rec.text()
        msg = JointState(name=["joint1"], position=[0.0], velocity=[0.0], effort=[0.0])
        sent = [k for k in range(500) if not 100 <= k < 350]
        for k in sent:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
            pub.publish(msg)
        assert pub.wait_for_all_acked(Duration(seconds=30)), rec.text()
    finally:
        code = rec.stop(signal.SIGINT)
    assert code == 0, rec.text()
    assert read_all(bag)["/joint_states"] == len(sent)
    assert "250 of 500 states missing from /joint_states" in rec.text(), rec.text()


def _realtime_graph(tmp_path, bag):
    scen = str(FIXTURES / "q5_obstacle_avoidance.yaml")
    ctrl = scenario_node("arm_control", "controller", tmp_path, scen)
    sim = scenario_node("arm_sim", "simulator", tmp_path, scen, "mode:=realtime", "marker_every:=1")
    rec = recorder(tmp_path, bag, topics=None)
    if not (rec.wait_for("recording") and sim.wait_for("starting")):
        stop_all(ctrl, sim, rec)
        raise AssertionError(rec.text() + sim.text())
    return ctrl, sim, rec


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_stopped_by_a_signal_leaves_a_complete_bag(tmp_path, sig):
    bag = tmp_path / "bag"
    ctrl, sim, rec = _realtime_graph(tmp_path, bag)
    try:
        time.sleep(1.5)
    finally:
        code = rec.stop(sig)
        stop_all(ctrl, sim)
    assert code == 0, rec.text()
    assert (bag / "metadata.yaml").is_file()
    counts = read_all(bag)
    assert counts["/joint_states"] > 200


def test_recorder_killed_leaves_finished_chunks_that_recover(tmp_path):
    bag = tmp_path / "bag"
    ctrl, sim, rec = _realtime_graph(tmp_path, bag)
    try:
        # markers every tick: well over the 1 MiB chunk size in a few seconds of an idle
        # machine; on one core shared with a busy loop the real-time graph and the
        # recorder get half of it (2.5 MiB in 30 s): the wait ends on the size, bounded
        deadline = time.monotonic() + 120
        mcap = bag / "bag.mcap"
        while time.monotonic() < deadline and (
            not mcap.exists() or mcap.stat().st_size < 3 * 2**20
        ):
            time.sleep(0.2)
        assert mcap.stat().st_size >= 3 * 2**20, "the recorder did not flush finished chunks"
    finally:
        rec.stop(signal.SIGKILL)
        stop_all(ctrl, sim)
    assert not (bag / "metadata.yaml").exists()  # what SIGKILL costs: no summary, no metadata
    res = recover(bag, tmp_path / "recovered")
    assert res.truncated  # a killed writer never wrote the file's summary and footer
    assert res.messages == sum(res.topics.values())
    assert res.topics.get("/joint_states", 0) > 100
    counts = read_all(tmp_path / "recovered")
    assert counts == res.topics
    # every complete chunk, in order: the states run on without going back
    from arm_control.bagdata import read_bag

    data = read_bag(tmp_path / "recovered")
    assert np.all(np.diff(data.t) > 0)
    # (until the first command the real-time simulator repeats its initial state every
    # 0.1 s, at most until the 1 s command timeout: read_bag keeps one state per stamp)
    assert 0 <= res.topics["/joint_states"] - data.t.size <= 11, (data.t.size, res.topics)


def _joint_state_cdr(typestore, stamp_ns: int) -> bytes:
    JointState = typestore.types["sensor_msgs/msg/JointState"]
    Header = typestore.types["std_msgs/msg/Header"]
    Time = typestore.types["builtin_interfaces/msg/Time"]
    msg = JointState(
        Header(Time(stamp_ns // 10**9, stamp_ns % 10**9), ""),
        ["joint1", "joint2", "joint3"],
        np.full(3, stamp_ns * 1e-9),
        np.zeros(3),
        np.zeros(3),
    )
    return bytes(typestore.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


@pytest.mark.parametrize(("max_size", "max_duration", "files"), [(0, 1.0, 5), (40_000, 0.0, None)])
def test_a_bag_split_by_duration_or_size_reads_back_whole(tmp_path, max_size, max_duration, files):
    """max_bag_duration / max_bag_size, as rosbag2 splits: <name>_<k>.mcap files and one
    metadata.yaml; rosbags reads every message back in order, and so does read_bag."""
    from arm_control.bagdata import read_bag
    from arm_sim.bagwriter import BagWriter

    ts = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "split"
    w = BagWriter(bag, max_size=max_size, max_duration_ns=int(max_duration * 1e9))
    key = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", ts, [])
    stamps = [k * 10_000_000 for k in range(500)]  # 5 s at 100 Hz
    for s in stamps:
        w.write(key, s, _joint_state_cdr(ts, s))
    w.close()
    mcaps = sorted(p.name for p in bag.glob("*.mcap"))
    if files is not None:
        assert mcaps == [f"split_{k}.mcap" for k in range(files)]
    else:
        assert len(mcaps) > 2, mcaps  # by size
    assert not list(bag.glob(".*"))  # no unfinished part left
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert sorted(meta["relative_file_paths"]) == mcaps and meta["message_count"] == 500
    assert meta["ros_distro"] == "jazzy"
    with AnyReader([bag], default_typestore=ts) as reader:
        got = [t for _, t, _ in reader.messages()]
    assert got == stamps
    data = read_bag(bag)
    np.testing.assert_allclose(data.t, np.array(stamps) / 1e9)
    np.testing.assert_allclose(data.q[:, 0], np.array(stamps) / 1e9)


def test_a_split_bag_left_unfinished_recovers_every_finished_split(tmp_path):
    from arm_sim.bagwriter import BagWriter

    ts = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "killed"
    w = BagWriter(bag, max_duration_ns=1_000_000_000)
    key = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", ts, [])
    for k in range(350):  # 3.5 s: three finished splits and the start of a fourth
        w.write(key, k * 10_000_000, _joint_state_cdr(ts, k * 10_000_000))
    w.writer.storage.bio.flush()  # what a killed recorder leaves: no close, no metadata
    assert not (bag / "metadata.yaml").exists()
    res = recover(bag, tmp_path / "recovered")
    assert res.topics["/joint_states"] >= 300  # every finished split
    with AnyReader([tmp_path / "recovered"], default_typestore=ts) as reader:
        got = [t for _, t, _ in reader.messages()]
    assert got == [k * 10_000_000 for k in range(len(got))]  # in order, none lost between
    meta = yaml.safe_load((tmp_path / "recovered" / "metadata.yaml").read_text())
    assert meta["rosbag2_bagfile_information"]["ros_distro"] == "jazzy"
