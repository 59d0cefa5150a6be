"""Which messages are a graph's (arm_msgs_py.graph_filter) and what the Foxglove bridge
relays per namespace (arm_sim.bridge_graphs), without ROS."""

from __future__ import annotations

import struct

from arm_msgs_py import names
from arm_msgs_py.configuration import configuration_text
from arm_msgs_py.graph_filter import FOREIGN_TIME_NS, GraphFilter, configuration_stamp
from arm_sim.bridge_graphs import BridgeGraphs

S = 1_000_000_000  # 1 s [ns]


def _stamped(frame: str, stamp_ns: int = 0) -> bytes:
    """A little-endian CDR message that starts with a std_msgs/Header."""
    raw = frame.encode() + b"\x00"
    sec, nsec = divmod(stamp_ns, S)
    return b"\x00\x01\x00\x00" + struct.pack("<iII", sec, nsec, len(raw)) + raw + b"rest"


def _string(text: str) -> bytes:
    raw = text.encode() + b"\x00"
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(raw)) + raw


def _configuration(graph: str, stamp_ns: int = 0) -> bytes:
    text = configuration_text("controller", stamp_ns, {"kp": 1.0}, graph, f"{graph}/c1")
    return _string(text)


def test_states_and_commands_of_another_graph_are_refused_and_counted():
    f = GraphFilter("gaaaa0001")
    assert f.keep(names.JOINT_STATES, _stamped("gaaaa0001/s1", 5), 5, 0.0)
    assert not f.keep(names.JOINT_STATES, _stamped("gbbbb0002/s9", 7), 7, 0.1)
    assert not f.keep(names.COMMANDS, _stamped("gbbbb0002/c9", 7), 7, 0.1)
    assert f.keep(names.COMMANDS, _stamped("gaaaa0001/c1", 5), 5, 0.1)
    assert f.refused == 2 and f.graph == "gaaaa0001"
    assert f.refusals() == f"{names.COMMANDS} 1, {names.JOINT_STATES} 1"


def test_a_stamped_message_far_from_the_graphs_time_is_another_graphs():
    f = GraphFilter("gaaaa0001")
    assert f.keep(names.JOINT_STATES, _stamped("gaaaa0001/s1", 3 * S), 3 * S, 0.0)
    assert f.keep(names.EE_POSE, _stamped("world", 3 * S + 10), 3 * S + 10, 0.0)
    far = 3 * S + 10 + FOREIGN_TIME_NS + 1  # far from the state and the last pose
    assert not f.keep(names.EE_POSE, _stamped("world", far), far, 0.0)
    assert not f.keep(names.CLOCK, b"", 500 * S, 0.0)  # another graph's clock
    assert f.keep(names.GOAL, _stamped("world", 0), 0, 0.0)  # a user's input: any stamp
    assert f.keep(names.MARKERS, b"", None, 0.0)  # no stamp, no identity: kept
    assert f.refused == 2
    assert f.refused_by_topic == {names.EE_POSE: 1, names.CLOCK: 1}


def test_a_reader_behind_on_the_states_keeps_its_graphs_other_topics():
    """A recorder that has taken the states up to 3 s while its graph's clock, setpoints
    and reports are at 5 s (its state reader is behind) keeps them: each continues its
    topic's stream. Another graph's, far from both, is still refused."""
    f = GraphFilter("gaaaa0001")
    assert f.keep(names.JOINT_STATES, _stamped("gaaaa0001/s1", 3 * S), 3 * S, 0.0)
    for k in range(1, 40):  # 0.1 s apart, up to 3.9 s ahead of the newest state taken
        t = 3 * S + k * S // 10
        assert f.keep(names.CLOCK, b"", t, 0.0), k
        assert f.keep(names.SETPOINT, _stamped("", t), t, 0.0), k
    assert not f.keep(names.CLOCK, b"", 500 * S, 0.0)  # another graph's clock
    assert not f.keep(names.SETPOINT, _stamped("", 0), 0, 0.0)  # far from both
    assert f.keep(names.JOINT_STATES, _stamped("gaaaa0001/s1", 6 * S), 6 * S, 0.0)
    # behind the newest state by over a second and before its topic's last: another's
    assert f.keep(names.CLOCK, b"", 6 * S, 0.0)
    assert not f.keep(names.CLOCK, b"", 4 * S, 0.0)
    assert f.refused_by_topic == {names.CLOCK: 2, names.SETPOINT: 1}


def test_a_reader_behind_on_the_reports_keeps_them():
    """A recorder that has taken the states up to 10 s while its graph's poses and task
    errors come in up to 3 s behind (their writer repairing them) keeps them: each
    continues its topic's stream forward. A pose that steps back, or one far ahead of its
    stream and of the states, is another graph's."""
    f = GraphFilter("gaaaa0001")
    assert f.keep(names.JOINT_STATES, _stamped("gaaaa0001/s1", 7 * S), 7 * S, 0.0)
    assert f.keep(names.EE_POSE, _stamped("world", 7 * S), 7 * S, 0.0)
    assert f.keep(names.TASK_ERRORS, _stamped("", 7 * S), 7 * S, 0.0)
    assert f.keep(names.JOINT_STATES, _stamped("gaaaa0001/s1", 10 * S), 10 * S, 0.0)
    for k in range(1, 30):  # 0.1 s apart, 2.9-0.1 s behind the newest state taken
        t = 7 * S + k * S // 10
        assert f.keep(names.EE_POSE, _stamped("world", t), t, 0.0), k
        assert f.keep(names.TASK_ERRORS, _stamped("", t), t, 0.0), k
    back = 7 * S + 5 * S // 10  # behind its topic's last kept, far behind the state
    assert not f.keep(names.EE_POSE, _stamped("world", back), back, 0.0)
    assert not f.keep(names.EE_POSE, _stamped("world", 30 * S), 30 * S, 0.0)
    assert f.refused_by_topic == {names.EE_POSE: 2}


def test_a_recorder_starts_at_time_zero_a_bridge_waits_for_the_first_state():
    recorder, bridge = GraphFilter(""), GraphFilter("", start_ns=None)
    assert not recorder.keep(names.CLOCK, b"", 500 * S, 0.0)  # before any state: 0 s
    assert bridge.keep(names.CLOCK, b"", 500 * S, 0.0)  # joined a running graph
    assert bridge.keep(names.JOINT_STATES, _stamped("gaaaa0001/s1", 500 * S), 500 * S, 0.0)
    assert not bridge.keep(names.CLOCK, b"", 3 * S, 0.0)  # now it knows the graph's time


def test_a_configuration_of_another_graph_is_refused():
    data = _configuration("gbbbb0002", 42)
    assert configuration_stamp(data, 7) == (42, "gbbbb0002")
    assert configuration_stamp(_string("not: [a configuration"), 7) == (7, "")
    assert configuration_stamp(b"\x00\x01", 7) == (7, "")  # not even a String
    f = GraphFilter("gaaaa0001")
    assert f.keep(names.CONFIGURATION, _configuration("gaaaa0001"), None, 0.0, "gaaaa0001")
    assert not f.keep(names.CONFIGURATION, data, None, 0.0, "gbbbb0002")


def test_the_bridge_shows_one_graph_per_namespace_and_names_each_refused_sender_once():
    g = BridgeGraphs("/left", "gaaaa0001")
    assert g.keep("/left/joint_states", _stamped("gaaaa0001/s1"), 0, 0.0)
    assert not g.keep("/left/joint_states", _stamped("gbbbb0002/s9"), 0, 0.0)
    # another namespace: its first graph is its own
    assert g.keep("/right/joint_states", _stamped("gcccc0003/s1"), 0, 0.0)
    assert not g.keep("/right/arm/joint_commands", _stamped("gaaaa0001/c1"), 0, 0.0)
    assert g.keep("/unrelated/topic", b"anything", None, 0.0)  # not a graph's topic
    told = g.untold()
    assert [t for t, _ in told] == ["/left/joint_states", "/right/arm/joint_commands"]
    assert "/left/joint_states: refusing the messages of another graph (gbbbb0002" in told[0][1]
    assert "serves graph gcccc0003" in told[1][1]
    assert g.untold() == [] and g.refused == 2
    # a configuration of another graph, read from its text
    assert not g.keep("/left/arm/configuration", _configuration("gbbbb0002"), None, 0.0)
    assert g.keep("/left/arm/configuration", _configuration("gaaaa0001"), None, 0.0)
