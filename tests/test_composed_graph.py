"""``bringup --composed``: the simulator and the controller in one process, the controller's
loop inside the simulator's (read -> update -> write), the trajectory, the recorder and
the bridge as processes.  Lockstep equals the offline loop; in real time the stack
switches from ``ros2 param set`` and from Foxglove, and every topic is still published
and recorded; Q5's barrier holds at speed with the other core busy, in both modes.

Every wait is bounded; each test run has its own ROS_DOMAIN_ID and stops only the
processes it started."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import numpy as np
import pytest
from test_foxglove_bridge import connect, free_port

from arm_control.bagdata import read_bag
from arm_control.metrics import clearances, run_joint_positions
from arm_control.offline import run_scenario
from arm_msgs_py import diagnostics as diag
from arm_sim.realtime_verdict import RealTimeFigures, verdict
from arm_sim.scenario import load_scenario
from arm_sim.world import Obstacles

from rosgraph import FIXTURES, Proc, bringup, ros2

pytestmark = pytest.mark.ros


def recorded(tmp_path, scenario, *args):
    bag = tmp_path / f"{scenario}_bag"
    res = bringup(scenario, "--record", str(bag), *args)
    assert res.returncode == 0, res.stdout + res.stderr
    return read_bag(bag), res.stdout + res.stderr


@pytest.mark.parametrize(
    "scenario,engine",
    [
        ("q2_joint_space", "native"),
        ("q3_operational_space", "native"),
        ("q4_task_hierarchy", "native"),
        ("q5_obstacle_avoidance", "native"),
        ("q5_obstacle_avoidance", "mujoco"),
    ],
)
def test_composed_lockstep_equals_the_offline_loop(tmp_path, scenario, engine):
    extra = tmp_path / "engine.yaml"
    extra.write_text(f"simulator:\n  ros__parameters:\n    engine: {engine}\n")
    graph, out = recorded(tmp_path, scenario, "--composed", "--params", str(extra))
    assert "composed: the controller in the simulator's loop" in out and "(reached)" in out, out
    offline = run_scenario(load_scenario(FIXTURES / f"{scenario}.yaml", extra))
    assert graph.t.shape == offline.t.shape
    np.testing.assert_allclose(graph.t, offline.t, atol=1e-12)
    np.testing.assert_allclose(graph.q, offline.q, atol=1e-9)
    np.testing.assert_allclose(graph.qd, offline.qd, atol=1e-9)
    np.testing.assert_allclose(graph.tau[:-1], offline.tau[:-1], atol=1e-8)
    # the controller still publishes its task errors for the recorder, one row a state
    first = next(iter(graph.task_errors.values()))
    assert np.isfinite(first[:-1]).all()


def test_two_composed_runs_give_identical_joint_states(tmp_path):
    a, _ = recorded(tmp_path / "a", "q5_obstacle_avoidance", "--duration", "1.0", "--composed")
    b, _ = recorded(tmp_path / "b", "q5_obstacle_avoidance", "--duration", "1.0", "--composed")
    assert a.t.size == b.t.size == 1001
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)


# Long enough for three ``ros2 param`` calls (a CLI process each, seconds apiece on a
# loaded machine) and the Foxglove client's changes to land inside the run
RUN_S = 900  # sim s: a bound; the test stops the run once its calls are answered


def test_composed_real_time_switches_the_stack_from_ros2_param_and_from_foxglove(tmp_path):
    """Real time, recorded, with the bridge: the controller in the simulator's loop keeps
    its parameters (the same validation and reasons), takes a change at the next tick,
    and still publishes commands, task errors and diagnostics for the recorder.  The run
    lasts as long as the calls take (a client beside three real-time threads on two cores
    may wait tens of seconds for an answer on a slow machine), then is interrupted: every
    node stops cleanly and the bag is finished."""
    port = free_port()
    bag = tmp_path / "bag"
    proc = Proc(
        "ros2", "run", "arm_bringup", "bringup", str(FIXTURES / "q5_obstacle_avoidance.yaml"),
        "--composed", "--realtime", "--duration", str(RUN_S), "--record", str(bag),
        "--foxglove", str(port),
        log=tmp_path / "bringup.log",
    )  # fmt: skip
    client = None
    try:
        assert proc.wait_for("starting", 90.0), proc.text()[-3000:]
        ok = ros2("param", "set", "/controller", "task_stack", "[operational, posture]")
        assert ok.returncode == 0 and "Set parameter successful" in ok.stdout, ok.stdout + ok.stderr
        assert proc.wait_for("task stack: operational > posture", 10.0), proc.text()[-2000:]
        bad = ros2("param", "set", "/controller", "task_stack", "[operational, flying]")
        assert bad.returncode != 0 and "unknown task" in bad.stdout, bad.stdout
        bad = ros2("param", "set", "/controller", "tasks.posture.kp", "nan")
        assert bad.returncode != 0 and "tasks.posture.kp" in bad.stdout, bad.stdout
        client = connect(f"ws://127.0.0.1:{port}", proc)
        assert client.wait_for(
            lambda: (
                "controller.task_stack" in {p["name"] for p in (client.get_parameters([]) or [])}
            ),
            20.0,
        )
        back = ["obstacle", "operational", "posture"]
        reply = client.set_parameters({"controller.task_stack": back})
        assert reply == [{"name": "controller.task_stack", "value": back}], (reply, client.statuses)
        assert proc.wait_for("task stack: obstacle > operational > posture", 10.0)
        reply = client.set_parameters({"controller.task_stack": ["operational", "flying"]})
        assert reply[0]["value"] == back  # refused: unchanged
        client.close()
        client = None
        time.sleep(3.0)  # commands under the last stack
        assert proc.p.poll() is None, proc.text()[-3000:]  # still running: the bound holds
    finally:
        if client is not None:
            client.close()
        code = proc.stop(timeout=120.0)  # SIGINT: the nodes stop, then the recorder
    text = proc.text()
    assert "bringup: interrupted" in text and "composed" in text, text[-3000:]
    statuses = re.findall(r"^  (\w+) +exit (\S+)$", text, re.M)
    assert len(statuses) == 5 and all(c == "0" for _, c in statuses), (statuses, text[-3000:])
    assert "  recorded   " in text and code == 1, (code, text[-3000:])  # 1: not run to its end
    data = read_bag(bag)
    stacks = [s.task_stack for s in data.segments]
    assert stacks == [
        ("obstacle", "operational", "posture"),
        ("operational", "posture"),
        ("obstacle", "operational", "posture"),
    ], stacks
    # the commands on their topic, one for each state, and the loop's figures
    from rosbags.highlevel import AnyReader

    commands, states, loops = set(), set(), []
    with AnyReader([bag]) as reader:
        wanted = [
            c
            for c in reader.connections
            if c.topic in ("/joint_states", "/arm/joint_commands", "/diagnostics")
        ]
        for conn, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/diagnostics":
                for st in msg.status:
                    values = {kv.key: kv.value for kv in st.values}
                    if diag.LOOP in values:
                        loops.append((st.name, values[diag.LOOP]))
                continue
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            (states if conn.topic == "/joint_states" else commands).add(stamp)
    # every command answers a state of the run (a stamp on the state grid, not beyond the
    # last), and the controller commanded in every stretch of the stack.  How many a bag
    # holds is not asserted: the recorder, a normal process beside three real-time ones on
    # two cores, loses stretches of both topics on a busy machine (its reader keeps 1,000
    # samples); the figures of a loaded machine are make bench's
    dt_ns = 1_000_000
    assert len(states) > 1000 and len(commands) > 1000, (len(states), len(commands))
    last = max(states)
    assert all(c % dt_ns == 0 and c <= last for c in commands)
    starts = [s.start for s in data.segments] + [float("inf")]
    for t0, t1 in zip(starts, starts[1:]):
        assert any(t0 * 1e9 <= c < t1 * 1e9 for c in commands), (t0, t1)
    assert ("arm/simulator", "composed") in loops and ("arm/controller", "composed") in loops


SAFETY_TRAJECTORY = "trajectory:\n  ros__parameters:\n    times: [0.0, 0.5]\n"


@pytest.mark.parametrize("mode", ["processes", "composed"])
def test_real_time_q5_at_speed_with_the_other_core_busy_keeps_the_barrier(tmp_path, mode):
    """Q5's path in 0.5 s (the end effector at up to ~6 m/s), in real time, recorded, with
    a busy loop on the other core: the end effector and every link stay outside
    obstacles.safety_distance, and the arm reaches the goal."""
    fast = tmp_path / "fast.yaml"
    fast.write_text(SAFETY_TRAJECTORY)
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        graph, out = recorded(
            tmp_path, "q5_obstacle_avoidance", "--realtime", "--duration", "3.0",
            "--params", str(fast), "--composed" if mode == "composed" else "--separate",
        )  # fmt: skip
    finally:
        hog.kill()
        hog.wait()
    assert "(reached)" in out, out
    scen = load_scenario(FIXTURES / "q5_obstacle_avoidance.yaml", fast)
    world = Obstacles.from_params(scen.common)
    ee, links = clearances(graph, world)
    assert ee.min() >= world.safety_distance, (ee.min(), out[-2000:])
    assert links.min() >= world.safety_distance, (links.min(axis=0), out[-2000:])
    tip = run_joint_positions(graph)[:, -1]
    np.testing.assert_allclose(tip[-1], [0.8, 2.0], atol=0.02, err_msg=out[-2000:])
    # the end-effector poses the recording holds are the plant's forward kinematics
    held = np.isfinite(graph.ee[:, 1]).nonzero()[0]
    assert held.size > 100, held.size
    np.testing.assert_allclose(graph.ee[held, 1:], tip[held], atol=1e-9)


def _verdict_of(out: str) -> tuple[str, RealTimeFigures]:
    """The summary's verdict line and the figures it printed (parsed back)."""
    late = re.search(
        r"late ticks +(\d+) of (\d+) \(\S+ %\); the worst started (\S+) ms late, at t = (\S+) s",
        out,
    )
    lat = re.search(r"state to command p50 (\S+) ms, p99 (\S+) ms", out)
    answered = re.search(r"answered +(\S+) % of the states", out)
    verdict = re.search(r"verdict +(.*) \(the goals: docs/realtime.md\)", out)
    assert late and lat and answered and verdict, out[-3000:]
    figures = RealTimeFigures(
        ticks=int(late.group(2)), late=int(late.group(1)), p50_us=1e3 * float(lat.group(1)),
        p99_us=1e3 * float(lat.group(2)), answered=float(answered.group(1)) / 100,
        worst_us=1e3 * float(late.group(3)), worst_at_s=float(late.group(4)), period_s=0.001,
    )  # fmt: skip
    return verdict.group(1), figures


def test_the_summary_says_whether_real_time_held_and_a_run_that_cannot_says_why(tmp_path):
    """A composed real-time run: the summary's verdict is the one its own figures give (held
    or not: the machine decides).  The same run at 50 kHz, which Python cannot step: it
    says real time did not hold, naming the late ticks."""
    res = bringup("q4_task_hierarchy", "--composed", "--realtime", "--duration", "2.0")
    assert res.returncode == 0, res.stdout + res.stderr
    said, figures = _verdict_of(res.stdout)
    held, _ = verdict(figures)
    assert said.startswith("real time held" if held else "real time did not hold: "), said
    fast = tmp_path / "fast.yaml"
    fast.write_text("simulator:\n  ros__parameters:\n    control_period: 0.00002\n")
    res = bringup(
        "q4_task_hierarchy", "--composed", "--realtime", "--duration", "0.2", "--params", str(fast)
    )
    assert res.returncode == 0, res.stdout + res.stderr
    said = re.search(r"verdict +(.*)", res.stdout).group(1)
    assert re.match(r"real time did not hold: \d+ late ticks \(\S+ %, goal <= 0.5 %\)", said), said
