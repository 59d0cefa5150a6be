"""The node graph in separate processes: same results as offline, deterministic,
switchable at runtime, real-time mode.  Every wait is bounded; each test run has
its own ROS_DOMAIN_ID and stops only the processes it started."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from arm_bringup.cli import with_placement
from arm_control.bagdata import read_bag
from arm_control.offline import run_scenario
from arm_sim.scenario import load_scenario

from rosgraph import FIXTURES, bringup, recorder, ros2, scenario_node, stop_all, wait_for_clock

pytestmark = pytest.mark.ros


def recorded(tmp_path, scenario, *args):
    bag = tmp_path / f"{scenario}_bag"
    # the process graph unless the arguments name another placement
    res = bringup(scenario, *with_placement(["--record", str(bag), *args]))
    assert res.returncode == 0, res.stdout + res.stderr
    return read_bag(bag), res.stdout


@pytest.mark.parametrize("engine", ["native", "mujoco"])
@pytest.mark.parametrize(
    "scenario",
    ["q2_joint_space", "q3_operational_space", "q4_task_hierarchy", "q5_obstacle_avoidance"],
)
def test_graph_reaches_the_offline_result_to_numerical_precision(tmp_path, scenario, engine):
    """In lockstep the graph computes exactly what the offline loop computes, with either
    engine."""
    extra = tmp_path / "engine.yaml"
    extra.write_text(f"simulator:\n  ros__parameters:\n    engine: {engine}\n")
    graph, out = recorded(tmp_path, scenario, "--params", str(extra))
    offline = run_scenario(load_scenario(FIXTURES / f"{scenario}.yaml", extra))
    assert "s (reached)" in out, out
    assert graph.t.shape == offline.t.shape
    np.testing.assert_allclose(graph.t, offline.t, atol=1e-12)
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9)
    np.testing.assert_allclose(graph.qd, offline.qd, atol=1e-9)
    np.testing.assert_allclose(graph.tau[:-1], offline.tau[:-1], atol=1e-8)


def test_graph_equals_offline_when_the_trajectory_stops_mid_run(tmp_path):
    """The controller node and the offline loop share the setpoint buffer: after the
    trajectory's last setpoint both wait, give up and hold it at rest, alike."""
    stop = tmp_path / "stop.yaml"
    stop.write_text("trajectory:\n  ros__parameters:\n    stop_time: 1.0\n")
    graph, out = recorded(
        tmp_path, "q3_operational_space", "--duration", "2.0", "--params", str(stop)
    )
    assert "s (reached)" in out, out
    path = FIXTURES / "q3_operational_space.yaml"
    offline = run_scenario(load_scenario(path, stop), duration=2.0)
    assert graph.t.shape == offline.t.shape
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9)
    np.testing.assert_allclose(graph.tau[:-1], offline.tau[:-1], atol=1e-8)
    # the bag has no setpoint after the stop, and the stop changed the motion
    after = graph.t > 1.0 + 1e-9
    assert np.all(np.isnan(graph.setpoint["x"][after, 0]))
    assert np.all(np.isfinite(graph.setpoint["x"][~after, 0]))
    unstopped = run_scenario(path, duration=2.0)
    assert np.abs(unstopped.q - offline.q).max() > 1e-3


def test_a_round_obstacle_of_100_segments_through_the_graph(tmp_path):
    """A polygon of 100 segments on Q5's path (400 barrier rows a tick, in the task
    errors too): the graph runs it in lockstep as offline does, no body enters beta,
    and the arm goes around it to the goal."""
    from arm_control.metrics import clearances
    from arm_sim.world import Obstacles

    a = np.linspace(0.0, 2.0 * np.pi, 101)
    pts = np.column_stack([1.65 + 0.25 * np.cos(a), 1.2 + 0.25 * np.sin(a)])
    segs = np.concatenate([pts[:-1], pts[1:]], axis=1).ravel().tolist()
    overlay = tmp_path / "polygon.yaml"
    overlay.write_text(
        "/**:\n  ros__parameters:\n    obstacles:\n      segments: "
        + "[" + ", ".join(repr(v) for v in segs) + "]\n"
    )  # fmt: skip
    graph, out = recorded(tmp_path, "q5_obstacle_avoidance", "--params", str(overlay))
    assert "s (reached)" in out, out
    scen = load_scenario(FIXTURES / "q5_obstacle_avoidance.yaml", overlay)
    world = Obstacles.from_params(scen.common)
    assert len(world) == 100
    offline = run_scenario(scen)
    assert graph.t.shape == offline.t.shape
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9, err_msg=out)
    assert graph.task_errors["obstacle"].shape[1] == 400
    ee, links = clearances(graph, world)
    assert min(ee.min(), links.min()) >= world.safety_distance
    np.testing.assert_allclose(graph.ee[-1, 1:], [0.8, 2.0], atol=0.02)


def test_two_runs_give_identical_joint_states(tmp_path):
    a, _ = recorded(tmp_path / "a", "q5_obstacle_avoidance", "--duration", "1.5")
    b, _ = recorded(tmp_path / "b", "q5_obstacle_avoidance", "--duration", "1.5")
    assert a.t.size == b.t.size == 1501
    assert np.array_equal(a.q, b.q) and np.array_equal(a.qd, b.qd) and np.array_equal(a.tau, b.tau)


def test_in_process_graph_gives_the_same_result(tmp_path):
    graph, out = recorded(tmp_path, "q5_obstacle_avoidance", "--duration", "1.5", "--in-process")
    assert "in-process" in out
    offline = run_scenario(FIXTURES / "q5_obstacle_avoidance.yaml", duration=1.5)
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9)


def test_switching_the_stack_at_runtime_from_another_process(tmp_path):
    scen = str(FIXTURES / "q4_task_hierarchy.yaml")
    ctrl = scenario_node("arm_control", "controller", tmp_path, scen)
    sim = scenario_node("arm_sim", "simulator", tmp_path, scen, "mode:=realtime")
    try:
        assert ctrl.wait_for("task stack"), ctrl.text()
        assert sim.wait_for("starting"), sim.text()
        ok = ros2("param", "set", "/controller", "task_stack", "[operational, posture]")
        assert ok.returncode == 0 and "Set parameter successful" in ok.stdout, ok.stdout + ok.stderr
        got = ros2("param", "get", "/controller", "task_stack")
        assert "['operational', 'posture']" in got.stdout, got.stdout
        assert ctrl.wait_for("task stack: operational > posture")
        for args, reason in (
            (("task_stack", "[orientation, flying]"), "unknown task"),
            (("task_stack", "[]"), "at least one"),
            (("tasks.posture.kp", "-5.0"), "tasks.posture.kp"),
            (("tasks.joint.kd", "nan"), "tasks.joint.kd"),
            (("tasks.joint.kp", "fast"), "expected a number"),
            (("task_stack", "[obstacle]"), "obstacles.segments"),
            (("arm.link_lengths", "[2.0, 2.0, 2.0]"), "read-only"),
        ):
            bad = ros2("param", "set", "/controller", *args)
            assert bad.returncode != 0, (args, bad.stdout)
            assert "Setting parameter failed" in bad.stdout and reason in bad.stdout, (
                args,
                bad.stdout,
            )
        # the running stack is untouched, and a good gain change is accepted
        assert (
            "['operational', 'posture']" in ros2("param", "get", "/controller", "task_stack").stdout
        )
        assert ros2("param", "set", "/controller", "tasks.operational.kp", "150").returncode == 0
        assert (
            "Double value is: 150.0"
            in ros2("param", "get", "/controller", "tasks.operational.kp").stdout
        )
        listed = ros2("param", "list", "/controller").stdout
        assert "task_stack" in listed and "obstacles.safety_distance" in listed
        time.sleep(0.5)
        assert "no command" not in sim.text()  # the controller kept answering throughout
    finally:
        codes = stop_all(ctrl, sim)
    assert codes == [0, 0]


def test_real_time_mode_steps_on_the_wall_clock(tmp_path):
    scen = str(FIXTURES / "q4_task_hierarchy.yaml")
    ctrl = scenario_node("arm_control", "controller", tmp_path, scen)
    sim = scenario_node("arm_sim", "simulator", tmp_path, scen, "mode:=realtime")
    rec_bag = tmp_path / "rt_bag"
    rec = recorder(tmp_path, rec_bag)
    try:
        assert sim.wait_for("starting"), sim.text()
        t0 = time.monotonic()
        time.sleep(2.0)
        wall = time.monotonic() - t0
    finally:
        stop_all(sim, ctrl, rec)  # the producer first: the recorder takes what it published
    data = read_bag(rec_bag)
    span = data.t[-1] - data.t[0]
    # sim time never runs ahead of the wall clock (how close it keeps up depends on the
    # machine: make bench measures the late ticks)
    assert 0.0 < span <= wall + 0.3, (span, wall)
    assert np.all(np.diff(data.t) > 0)


def _commands(bag) -> dict[int, np.ndarray]:
    """Every /arm/joint_commands message of a bag: stamp [ns] -> effort."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/arm/joint_commands"]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            out[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = np.array(
                msg.effort
            )
    return out


def _outages(graph, commands):
    """The controller's outages a bag shows, as ControllerOutage, from the torques the
    simulator applied: an outage starts at the first state whose step was not its own
    command (the safe torque instead), and ends at the state where a command from then on
    was applied (its stamp is the state the controller answered: the one it had
    pending when it stopped, or one it took later)."""
    from arm_control.offline import ControllerOutage

    stamps = np.round(graph.t * 1e9).astype(np.int64)

    def applied(k, stamp):
        return stamp in commands and np.allclose(graph.tau[k], commands[stamp], atol=1e-12, rtol=0)

    out, k = [], 0
    while k < len(stamps) - 1:
        if applied(k, int(stamps[k])):
            k += 1
            continue
        silent = int(stamps[k])
        found = None
        for r in range(k, len(stamps) - 1):
            answers = [s for s in commands if silent <= s <= stamps[r] and applied(r, s)]
            if answers:
                found = (r, answers[0])
                break
        if found is None:
            return out
        r, answer = found
        tau = tuple(float(v) for v in commands[answer])  # the answer as the controller gave it
        out.append(ControllerOutage(silent, int(answer), int(stamps[r]), tau))
        k = r + 1
    return out


def test_graph_equals_offline_through_a_controller_fault_and_resume(tmp_path, ros_node):
    """The fault drill: the controller is stopped (SIGSTOP) mid-run, the simulator
    (once the controller's participant's lease has run out: it is gone) applies the safe
    torque in real time, the controller is continued
    (SIGCONT) and answers, and lockstep resumes.  The bag says which state the
    controller stopped at, which it answered on its return (and with what torque: a
    state the stop caught waiting for its setpoint is answered with what was there) and
    which state that answer was applied to; the offline runner, driving the same cores
    with that outage, computes the same run to 1e-9."""
    import signal

    scen = FIXTURES / "q3_operational_space.yaml"
    # the safe torque steps in real time from the fault until the controller's participant is
    # discovered again (its announcements come every few seconds): room for that before the stop
    STOP = 10.0
    bag = tmp_path / "bag"
    rec = recorder(
        tmp_path, bag, "[/joint_states, /arm/joint_commands]", wait_for="[/arm/joint_commands]"
    )
    traj = scenario_node("arm_control", "trajectory", tmp_path, scen)
    ctrl = scenario_node("arm_control", "controller", tmp_path, scen, "require_setpoint:=true")
    sim = scenario_node(
        "arm_sim", "simulator", tmp_path, scen,
        "wait_for_subscribers:=3", f"stop_time:={STOP:g}", "command_timeout:=1.0",
    )  # fmt: skip
    try:
        assert sim.wait_for("starting"), sim.text()
        # after a stretch of lockstep (sim time starts with the controller's first answer)
        assert wait_for_clock(ros_node, 0.2, timeout=60), sim.text()
        ctrl.p.send_signal(signal.SIGSTOP)
        # the controller is gone once its participant's lease (20 s) runs out
        assert sim.wait_for("applying the safe torque", timeout=90), sim.text()
        time.sleep(0.3)  # about 300 periods under the safe torque
        ctrl.p.send_signal(signal.SIGCONT)
        assert sim.wait_for("controller is back", timeout=60), sim.text()
        assert sim.wait_for(f"stop_time {STOP:g} s reached", timeout=120), sim.text()
    finally:
        if ctrl.p.poll() is None:
            ctrl.p.send_signal(signal.SIGCONT)
        codes = stop_all(sim, ctrl, traj, rec)
    assert codes == [0, 0, 0, 0]
    graph = read_bag(bag)
    outages = _outages(graph, _commands(bag))
    # each fault in the log is one outage in the bag (a busy machine may stall the controller
    # a second time after it came back: that one is replayed too)
    assert len(outages) == sim.text().count("applying the safe torque") >= 1, sim.text()
    silent_from, answer, resume, _ = outages[0]
    # the safe torque stepped (how many ticks depends on how fast the machine steps it)
    assert resume > silent_from, outages[0]
    assert silent_from > 100_000_000  # after a stretch of normal lockstep
    offline = run_scenario(scen, duration=STOP, outage=outages)
    assert graph.t.shape == offline.t.shape
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9)
    np.testing.assert_allclose(graph.qd, offline.qd, atol=1e-9)
    np.testing.assert_allclose(graph.tau[:-1], offline.tau[:-1], atol=1e-8)
    # and the outage mattered: without it the run differs
    assert np.abs(run_scenario(scen, duration=STOP).q - graph.q).max() > 1e-6


def test_the_nodes_bringup_started_stop_when_it_is_killed(tmp_path):
    """SIGKILL leaves bringup no time to stop its nodes: they stop themselves (the
    parent-death signal, SIGTERM), and the recorder's bag is finished, not left open."""
    import signal

    from rosgraph import Proc

    bag = tmp_path / "bag"
    proc = Proc(
        "ros2", "run", "arm_bringup", "bringup", str(FIXTURES / "q2_joint_space.yaml"), "--separate", "--duration", "600",
        "--record", str(bag), log=tmp_path / "bringup.log",
    )  # fmt: skip
    try:
        assert proc.wait_for("starting", timeout=60), proc.text()
        children = _children(proc.p.pid)
        assert len(children) >= 4, (children, proc.text())  # the nodes and the recorder
        os.kill(proc.p.pid, signal.SIGKILL)
        proc.p.wait(timeout=10)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and any(_alive(c) for c in children):
            time.sleep(0.1)
        assert not any(_alive(c) for c in children), children
    finally:
        for c in children if "children" in locals() else []:
            if _alive(c):
                os.kill(c, signal.SIGKILL)
    assert read_bag(bag).t.size > 0  # finished: it reads back


def _children(pid: int) -> list[int]:
    """The processes ``pid`` started (Linux)."""
    out = []
    for task in os.listdir(f"/proc/{pid}/task"):
        text = open(f"/proc/{pid}/task/{task}/children").read()
        out += [int(c) for c in text.split()]
    return out


def _alive(pid: int) -> bool:
    try:
        state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"  # a zombie has exited (its parent is gone: init reaps it)


def test_bringup_checks_the_bag_directory_first_and_takes_the_scenario_after_params(tmp_path):
    """A recording into a directory that exists is refused before any node starts; the
    scenario may come after the --params files; the summary's wall time includes the
    shutdown; with no placement given the graph runs composed."""
    taken = tmp_path / "taken"
    taken.mkdir()
    res = bringup("q2_joint_space", "--separate", "--record", str(taken), "--duration", "0.1")
    assert res.returncode == 2 and "already exists" in res.stderr, res.stdout + res.stderr
    assert "starting" not in res.stdout + res.stderr  # nothing was started
    extra = tmp_path / "short.yaml"
    extra.write_text("bringup:\n  ros__parameters:\n    duration: 0.2\n")
    t0 = time.monotonic()
    res = ros2(
        "run", "arm_bringup", "bringup", "--params", str(extra),
        str(FIXTURES / "q2_joint_space.yaml"), "--quiet", timeout=120,
    )  # fmt: skip
    wall = time.monotonic() - t0
    assert res.returncode == 0, res.stdout + res.stderr
    assert "sim time   0.200 s of 0.2 s (reached)" in res.stdout, res.stdout
    assert "(composed: the controller in the simulator's loop)" in res.stdout, res.stdout
    import re

    reported = float(re.search(r"wall time\s+([\d.]+) s", res.stdout).group(1))
    assert 0.0 < reported <= wall  # measured inside the same run, shutdown included


def test_a_split_recording_of_the_graph_equals_offline(tmp_path):
    """The recorder splitting by sim time (max_bag_duration 1 s): four files for Q3's 4 s,
    and the bag read back is the offline run to 1e-9, every state in it."""
    split = tmp_path / "split.yaml"
    split.write_text("recorder:\n  ros__parameters:\n    max_bag_duration: 1.0\n")
    graph, out = recorded(tmp_path, "q3_operational_space", "--params", str(split))
    bag = tmp_path / "q3_operational_space_bag"
    assert len(list(bag.glob("q3_operational_space_bag_*.mcap"))) >= 4
    offline = run_scenario(FIXTURES / "q3_operational_space.yaml")
    assert graph.t.shape == offline.t.shape
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9)
