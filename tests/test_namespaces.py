"""Two arms on one domain: each graph in its own namespace (``bringup --namespace``,
``-r __ns:=`` for ``ros2 run``), every topic, service and parameter under it, its clock
too; each recorded and equal to its offline run, with no cross-talk.

Every wait is bounded; each test run has its own ROS_DOMAIN_ID and stops only the
processes it started."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest
import yaml

from arm_control.bagdata import read_bag
from arm_control.offline import run_scenario
from arm_msgs_py import names
from arm_sim.scenario import load_scenario

from rosgraph import FIXTURES, Proc, node, ros2, stop_all

pytestmark = pytest.mark.ros

DURATION = 1.0


def _bringup(tmp_path, scenario: str, ns: str, *extra: str) -> Proc:
    return Proc(
        "ros2", "run", "arm_bringup", "bringup", str(FIXTURES / f"{scenario}.yaml"),
        "--namespace", ns, "--duration", str(DURATION), "--quiet",
        "--record", str(tmp_path / f"{ns[1:]}_bag"), *extra,
        log=tmp_path / f"bringup_{ns[1:]}.log",
    )  # fmt: skip


def _wait(procs: list[Proc], timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end and any(p.p.poll() is None for p in procs):
        time.sleep(0.1)


def _equal_to_offline(bag, scenario: str) -> None:
    run = read_bag(bag)
    offline = run_scenario(load_scenario(FIXTURES / f"{scenario}.yaml"), duration=DURATION)
    assert run.t.shape == offline.t.shape, (run.t[[0, -1]], offline.t[[0, -1]])
    np.testing.assert_allclose(run.t, offline.t, atol=1e-12)
    np.testing.assert_allclose(run.q, offline.q, atol=1e-9)
    np.testing.assert_allclose(run.qd, offline.qd, atol=1e-9)
    np.testing.assert_allclose(run.tau[:-1], offline.tau[:-1], atol=1e-8)


def test_two_namespaced_graphs_side_by_side_each_equal_its_offline_run(tmp_path):
    """Q5 in /left (separate processes) and Q4 in /right (composed) at once, in lockstep
    on one domain: each bag holds its own graph only (another arm's states or clock would
    break the equality, or the bag's time range), equal to its offline run to 1e-9."""
    left = _bringup(tmp_path, "q5_obstacle_avoidance", "/left", "--separate")
    right = _bringup(tmp_path, "q4_task_hierarchy", "/right", "--composed")
    try:
        _wait([left, right], 240.0)
    finally:
        codes = stop_all(left, right)
    assert codes == [0, 0], (left.text()[-3000:], right.text()[-3000:])
    for ns, scenario in (("/left", "q5_obstacle_avoidance"), ("/right", "q4_task_hierarchy")):
        bag = tmp_path / f"{ns[1:]}_bag"
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert meta["custom_data"]["arm.namespace"] == ns
        _equal_to_offline(bag, scenario)


def _namespaced(tmp_path, scenario: str, ns: str):
    """The fixture with its node sections named for ``ns`` (as a user writes it)."""
    text = (FIXTURES / f"{scenario}.yaml").read_text()
    path = tmp_path / f"{scenario}_{ns[1:]}.yaml"
    path.write_text(re.sub(r"^(?=[A-Za-z_]\w*:)", f"{ns}/", text, flags=re.M))
    return path


def test_ros2_run_of_every_node_in_a_namespace(tmp_path, ros_node):
    """``ros2 run`` of each node with ``-r __ns:=/left -r /clock:=/left/clock`` and the
    file's sections named /left/<node>: every topic of the graph and every node is under
    /left, nothing at the root, and the recorded run equals its offline run."""
    ns = "/left"
    params = _namespaced(tmp_path, "q5_obstacle_avoidance", ns)
    bag = tmp_path / "left_bag"
    remap = ["-r", f"__ns:={ns}", "-r", f"/clock:={ns}/clock", "--params-file", str(params)]
    procs = [
        node("arm_control", "controller", tmp_path / "controller.log", *remap,
             "-p", "require_setpoint:=true", "-p", "setpoint_wait:=while_published"),
        node("arm_control", "trajectory", tmp_path / "trajectory.log", *remap),
        node("arm_sim", "recorder", tmp_path / "recorder.log", *remap, "-p", f"output:={bag}",
             "-p", f"wait_for_publishers:=[{names.COMMANDS}, {names.SETPOINT}]"),
        node("arm_sim", "simulator", tmp_path / "simulator.log", *remap,
             "-p", "wait_for_subscribers:=3", "-p", f"stop_time:={DURATION}"),
    ]  # fmt: skip
    try:
        assert procs[-1].wait_for("reached after", 240.0), procs[-1].text()[-3000:]
        topics, nodes = set(), set()
        end = time.monotonic() + 30.0
        while time.monotonic() < end:
            topics = {t for t, _ in ros_node.get_topic_names_and_types()}
            nodes = set(ros_node.get_node_names_and_namespaces())
            if {f"{ns}{t}" for t in names.TOPIC_TYPES} - {f"{ns}{names.GOAL}"} <= topics:
                break
            time.sleep(0.2)
        ours = {t for t in topics if t not in ("/rosout", "/parameter_events")}
        assert all(t.startswith(f"{ns}/") for t in ours), sorted(ours)
        for t in set(names.TOPIC_TYPES) - names.INPUT_TOPICS - names.EVENT_TOPICS:
            assert f"{ns}{t}" in topics, (t, sorted(topics))
        for n in ("simulator", "controller", "trajectory", "recorder"):
            assert (n, ns) in nodes, sorted(nodes)
        listed = ros2("param", "get", f"{ns}/controller", "task_stack", timeout=90.0)
        assert "obstacle" in listed.stdout, listed
    finally:
        codes = stop_all(*procs)
    assert codes == [0, 0, 0, 0], [p.text()[-1500:] for p in procs]
    _equal_to_offline(bag, "q5_obstacle_avoidance")


def test_a_root_parameter_file_in_a_namespace_is_refused_with_the_fix(tmp_path):
    """A file whose sections name root nodes (``simulator:``) would give a node in /left
    none of its parameters: refused before rcl starts, saying how to name them."""
    proc = node(
        "arm_sim", "simulator", tmp_path / "simulator.log",
        "-r", "__ns:=/left", "--params-file", str(FIXTURES / "q5_obstacle_avoidance.yaml"),
    )  # fmt: skip
    proc.p.wait(timeout=60)
    text = proc.text()
    proc.stop()
    assert proc.p.returncode == 2, text
    assert "name them /left/" in text and "/**/" in text, text


def test_bringup_refuses_a_namespace_that_is_not_one():
    res = ros2("run", "arm_bringup", "bringup", str(FIXTURES / "q4_task_hierarchy.yaml"),
               "--namespace", "left/")  # fmt: skip
    assert res.returncode == 2
    assert "--namespace" in res.stderr and "starts with /" in res.stderr, res.stderr


def test_one_bridge_shows_both_graphs_and_sets_each_ones_parameters(tmp_path):
    """Two real-time graphs in /left and /right, one bridge (in the root namespace, every
    graph): a client sees each graph's topics under its namespace and each controller's
    parameters as <ns>/controller.<param>, and a set reaches that controller only."""
    from test_foxglove_bridge import connect, free_port

    port = free_port()
    graphs = [
        Proc(
            "ros2",
            "run",
            "arm_bringup",
            "bringup",
            str(FIXTURES / "q4_task_hierarchy.yaml"),
            "--namespace",
            ns,
            "--separate",
            "--realtime",
            "--duration",
            "120",
            "--quiet",
            log=tmp_path / f"bringup_{ns[1:]}.log",
        )  # fmt: skip
        for ns in ("/left", "/right")
    ]
    bridge = node("arm_sim", "foxglove_bridge", tmp_path / "bridge.log", "-p", f"port:={port}")
    client = None
    try:
        client = connect(f"ws://127.0.0.1:{port}", bridge)
        wanted = {f"{ns}{names.JOINT_STATES}" for ns in ("/left", "/right")}
        assert client.wait_for(lambda: wanted <= set(client.channels), 60.0), sorted(
            client.channels
        )
        keys = {f"{ns}/controller.task_stack" for ns in ("left", "right")}

        def params():
            return {p["name"]: p["value"] for p in (client.get_parameters([]) or [])}

        assert client.wait_for(lambda: keys <= set(params()), 60.0), sorted(params())
        reply = client.set_parameters({"left/controller.task_stack": ["posture"]})
        assert reply == [{"name": "left/controller.task_stack", "value": ["posture"]}]
        left = ros2("param", "get", "/left/controller", "task_stack", timeout=90.0).stdout
        right = ros2("param", "get", "/right/controller", "task_stack", timeout=90.0).stdout
        assert "orientation" not in left and "orientation" in right, (left, right)
    finally:
        if client is not None:
            client.close()
        stop_all(bridge, *graphs)
