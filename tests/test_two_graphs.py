"""Two graphs on one domain: a second simulator (or controller) started by mistake on the
same ROS_DOMAIN_ID, or a whole second graph.  Each graph carries an identity in its
states and commands (arm_msgs_py.sources): a node serves its own graph's and refuses,
counts and names the others', and the user's run goes on; of two controllers of one
graph the simulator serves the first it heard, and refuses and names the second."""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml
from test_foxglove_bridge import connect, free_port
from websockets.exceptions import ConnectionClosed

from arm_control.bagdata import read_bag
from arm_control.offline import run_scenario
from arm_sim.scenario import load_scenario

from rosgraph import FIXTURES, Proc, ros2, scenario_node, stop_all

pytestmark = pytest.mark.ros

Q5 = FIXTURES / "q5_obstacle_avoidance.yaml"
STRAY = "cafe0001"  # the second graph's identity


def wait_for(pred, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.1)
    return pred()


def _stray_graph(tmp_path, with_controller: bool) -> list[Proc]:
    """A second graph on the domain, in real time: a simulator (and its controller)."""
    procs = [
        scenario_node(
            "arm_sim",
            "simulator",
            tmp_path,
            Q5,
            "mode:=realtime",
            "wait_for_subscribers:=0",
            f"graph_id:={STRAY}",
            log="stray_simulator.log",
        )  # fmt: skip
    ]
    if with_controller:
        procs.append(
            scenario_node(
                "arm_control",
                "controller",
                tmp_path,
                Q5,
                f"graph_id:={STRAY}",
                "-r:__node:=stray_controller",
                log="stray_controller.log",
            )  # fmt: skip
        )
    assert wait_for(lambda: "starting:" in procs[0].text(), 60), procs[0].text()[-2000:]
    return procs


def test_a_second_graph_on_the_domain_leaves_a_lockstep_run_exact(tmp_path):
    """A second graph (a real-time simulator and its controller, another identity) runs
    on the domain while Q5 runs in lockstep, recorded: the run equals its offline run to
    1e-9 (no state, command, setpoint or clock of the other graph got in), the bag holds
    this graph only, and the controller and the simulator each name what they refuse."""
    stray = _stray_graph(tmp_path, with_controller=True)
    bag = tmp_path / "bag"
    graph = None
    try:
        graph = Proc(
            "ros2", "run", "arm_bringup", "bringup", str(Q5), "--separate", "--duration",
            "1.5", "--record", str(bag), log=tmp_path / "bringup.log",
        )  # fmt: skip
        graph.p.wait(timeout=240)
        assert stray[0].p.poll() is None and stray[1].p.poll() is None  # it ran throughout
    finally:
        codes = stop_all(graph, *stray)
    text = graph.text()
    assert codes[0] == 0, text[-4000:]
    run = read_bag(bag)
    offline = run_scenario(load_scenario(Q5), duration=1.5)
    assert run.t.shape == offline.t.shape, (run.t[[0, -1]], offline.t[[0, -1]])
    np.testing.assert_allclose(run.q, offline.q, atol=1e-9)
    np.testing.assert_allclose(run.qd, offline.qd, atol=1e-9)
    np.testing.assert_allclose(run.tau[:-1], offline.tau[:-1], atol=1e-8)
    # each side named the other graph once, the simulator by its process
    states = f"/joint_states: refusing the messages of another graph ({STRAY}, from /simulator"
    assert states in text and f"(pid {stray[0].p.pid} " in text, text[-4000:]
    assert f"/arm/joint_commands: refusing the messages of another graph ({STRAY}" in text
    assert text.count(states) == 1
    assert "messages of another graph or sender left out" in text
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["duration"]["nanoseconds"] <= 1.6e9  # no other graph's later times


def test_a_stray_simulator_is_never_driven_and_a_composed_run_goes_on(tmp_path):
    """A lone stray simulator (its own identity) next to a real-time composed Q5 run: the
    run's trajectory takes neither its states nor its clock (the run reaches its end in
    time, the safe torque never applied), and the stray is never answered.  The run's
    Foxglove bridge relays its own graph's states only, and names the stray."""
    from arm_msgs_py.cdr import header_frame_id

    port = free_port()
    graph = Proc(
        "ros2", "run", "arm_bringup", "bringup", str(Q5), "--composed", "--realtime",
        "--duration", "12", "--foxglove", str(port), log=tmp_path / "bringup.log",
    )  # fmt: skip
    stray, client = [], None
    try:
        assert wait_for(lambda: "starting:" in graph.text(), 60), graph.text()[-3000:]
        mark = len(graph.text())
        client = connect(f"ws://127.0.0.1:{port}", graph)
        assert client.wait_for(lambda: "/joint_states" in client.channels, 60), client.channels
        client.subscribe("/joint_states")
        stray = _stray_graph(tmp_path, with_controller=False)
        end = time.monotonic() + 120
        while graph.p.poll() is None and time.monotonic() < end:
            try:
                client.pump(0.2)
            except ConnectionClosed:  # the run ended: its bridge with it
                break
        late = graph.text()[mark:]
        assert "applying the safe torque" not in late, late[-3000:]
    finally:
        if client is not None:
            client.close()
        codes = stop_all(graph, *stray)
    assert codes[0] == 0, graph.text()[-3000:]
    assert "reached after" in graph.text()
    assert "answered 0.00 %" in stray[0].text(), stray[0].text()[-2000:]
    graphs = {header_frame_id(payload).partition("/")[0] for _, _, payload in client.messages}
    assert len(graphs) == 1 and STRAY not in graphs, graphs  # its own graph's states only
    assert f"/joint_states: refusing the messages of another graph ({STRAY}" in graph.text()


def test_a_second_controller_of_the_same_graph_is_refused_and_the_first_goes_on(tmp_path):
    """A second controller started by hand during a lockstep run takes the first simulator
    it hears as its graph, with another stack: the simulator refuses its commands and
    names it, and the run equals its offline run (none of its torques got in).  The
    simulator holds at t = 1 s (hold_at) until the second controller is up, however slowly
    it starts: a lockstep run would otherwise end before it joins."""
    bag = tmp_path / "bag"
    hold = tmp_path / "hold.yaml"
    hold.write_text("simulator:\n  ros__parameters:\n    hold_at: [1.0]\n")
    graph = Proc(
        "ros2", "run", "arm_bringup", "bringup", str(Q5), "--separate", "--duration",
        "6", "--params", str(hold), "--record", str(bag), log=tmp_path / "bringup.log",
    )  # fmt: skip
    second = None
    try:
        assert wait_for(lambda: "holding at t = 1.0" in graph.text(), 120), graph.text()
        second = scenario_node(
            "arm_control", "controller", tmp_path, Q5, "-r:__node:=controller2",
            "task_stack:=[posture]", log="second_controller.log",
        )  # fmt: skip
        assert wait_for(lambda: "task stack: posture" in second.text(), 120), second.text()
        let_go = ros2("param", "set", "/simulator", "hold_at", "[100.0]")
        assert let_go.returncode == 0, let_go.stdout + let_go.stderr
        graph.p.wait(timeout=240)
    finally:
        codes = stop_all(graph, second)
    text = graph.text()
    assert codes[0] == 0, text[-3000:]
    assert "serving graph" in second.text(), second.text()[-2000:]  # it took the identity
    assert "/arm/joint_commands: a second controller of graph" in text, text[-3000:]
    assert "refused, not mixed" in text
    run = read_bag(bag)
    offline = run_scenario(load_scenario(Q5), duration=6.0)
    assert run.t.shape == offline.t.shape
    np.testing.assert_allclose(run.q, offline.q, atol=1e-9)
    np.testing.assert_allclose(run.tau[:-1], offline.tau[:-1], atol=1e-8)
