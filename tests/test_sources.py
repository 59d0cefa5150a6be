"""Whose states and commands a reader takes (arm_msgs_py.sources), without ROS."""

from __future__ import annotations

import struct

import pytest

from arm_msgs_py.cdr import header_frame_id
from arm_msgs_py.paramspec import ParamError
from arm_msgs_py.sources import (
    NAME_WAIT_S,
    TAKEOVER_MESSAGES,
    TAKEOVER_S,
    GraphSources,
    check_graph_id,
    new_graph_id,
)


def test_a_reader_takes_its_graph_and_refuses_and_names_another_once():
    g = GraphSources("/joint_states", "the simulator", "aaaa0001")
    assert g.take("aaaa0001/s1", 0.0)
    assert not g.take("bbbb0002/s9", 0.1) and not g.take("bbbb0002/s9", 0.2)
    assert g.refused == 2
    assert g.untold() == [("bbbb0002/s9", True)] and g.untold() == []
    line = g.refusal_line("bbbb0002/s9", True, "/simulator (pid 7 on host)")
    assert "another graph (bbbb0002, from /simulator (pid 7 on host))" in line
    assert "serves graph aaaa0001" in line
    assert g.take("", 0.3)  # no identity (a tool): taken as before


def test_a_sender_is_named_once_its_node_is_known_or_after_a_wait():
    """A stray's states can come before its latched configuration (which names its node,
    pid and host): the reader holds the line back until it knows the sender, or until it
    has refused it for NAME_WAIT_S (then it names what it can)."""
    g = GraphSources("/joint_states", "the simulator", "aaaa0001")
    known: set[str] = set()
    assert g.take("aaaa0001/s1", 0.0)
    assert not g.take("bbbb0002/s9", 1.0) and not g.take("cccc0003/s8", 1.0)
    assert g.untold(known.__contains__, 1.5) == []  # neither is known yet
    known.add("bbbb0002/s9")  # its configuration came in
    assert g.untold(known.__contains__, 1.6) == [("bbbb0002/s9", True)]
    assert g.untold(known.__contains__, 1.0 + NAME_WAIT_S - 0.01) == []
    assert g.untold(known.__contains__, 1.0 + NAME_WAIT_S) == [("cccc0003/s8", True)]
    assert g.untold(known.__contains__, 9.0) == []  # each once


def test_without_an_identity_the_first_graph_heard_is_its_own():
    g = GraphSources("/joint_states", "the simulator")
    assert g.take("cccc0003/s1", 0.0) and g.graph == "cccc0003"
    assert not g.take("dddd0004/s2", 0.0)


def test_a_second_sender_of_the_graph_is_refused_until_the_first_goes_silent():
    g = GraphSources("/arm/joint_commands", "the controller", "aaaa0001")
    assert g.take("aaaa0001/c1", 0.0)
    assert not g.take("aaaa0001/c2", 0.5)  # a second controller started by hand
    assert g.take("aaaa0001/c1", 0.9)
    assert g.untold() == [("aaaa0001/c2", False)]
    assert "a second controller of graph aaaa0001" in g.refusal_line("aaaa0001/c2", False, "x")
    # silent past TAKEOVER_S alone (a slow lockstep tick): still refused
    assert not g.take("aaaa0001/c2", 0.9 + TAKEOVER_S + 0.01)
    # silent, while the other sent more than TAKEOVER_MESSAGES: it is served (a restart)
    t = 0.9 + TAKEOVER_S + 0.02
    for _ in range(TAKEOVER_MESSAGES - 1):
        assert not g.take("aaaa0001/c2", t)
    assert g.take("aaaa0001/c2", t)
    assert not g.take("aaaa0001/c1", t)


def test_graph_ids_are_tokens():
    new = new_graph_id()
    assert len(new) == 9 and new[0] == "g" and new != new_graph_id()
    assert check_graph_id("lab_arm-2") == "lab_arm-2" and check_graph_id("") == ""
    for bad in ("a/b", "x" * 33, "ü"):
        with pytest.raises(ParamError, match="graph_id"):
            check_graph_id(bad)


def _header(frame: str, little: bool = True) -> bytes:
    e = "<" if little else ">"
    raw = frame.encode() + b"\x00"
    head = b"\x00\x01\x00\x00" if little else b"\x00\x00\x00\x00"
    return head + struct.pack(f"{e}iI", 3, 5) + struct.pack(f"{e}I", len(raw)) + raw + b"rest"


def test_the_frame_id_is_read_from_the_header_alone():
    assert header_frame_id(_header("aaaa0001/s1")) == "aaaa0001/s1"
    assert header_frame_id(_header("aaaa0001/s1", little=False)) == "aaaa0001/s1"
    assert header_frame_id(_header("")) == ""
    assert header_frame_id(b"\x00\x01\x00\x00") == ""  # too short: the full reader says why
    assert header_frame_id(_header("abc")[:18]) == ""  # truncated inside the string
