"""Reliability in separate processes: bad input at every boundary, faults, nothing lost.

Each test starts its own nodes (own ROS_DOMAIN_ID), bounds every wait, and stops
only the processes it started.
"""

from __future__ import annotations

import re
import signal
import time

import malformed
import numpy as np
import pytest

from arm_control.bagdata import read_bag

from rosgraph import FIXTURES, recorder, scenario_node, spin_for, stop_all, wait_for_clock

pytestmark = pytest.mark.ros
Q4 = str(FIXTURES / "q4_task_hierarchy.yaml")


def test_malformed_messages_are_rejected_counted_and_nothing_breaks(tmp_path, ros_node):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from arm_msgs_py.ros_qos import CONTROL_QOS, VIEW_QOS

    ctrl = scenario_node("arm_control", "controller", tmp_path, Q4)
    # a second controller whose state input only this test feeds (the first one reads states at
    # depth 1, newest first, so a bad state there could be replaced by a good one unread)
    probe = scenario_node(
        "arm_control",
        "controller",
        tmp_path,
        Q4,
        "state_queue_depth:=1000",
        "-r:__node:=controller_probe",
        "-r:/joint_states:=/probe/joint_states",
        "-r:/arm/joint_commands:=/probe/joint_commands",
        "-r:/arm/setpoint:=/probe/setpoint",
        "-r:/arm/task_errors:=/probe/task_errors",
        log="probe.log",
    )
    sim = scenario_node("arm_sim", "simulator", tmp_path, Q4, "mode:=realtime")
    # and a simulator whose command input only this test feeds (a second publisher of the
    # real simulator's commands would be refused as a second graph: arm_msgs_py.sources)
    sim_probe = scenario_node(
        "arm_sim",
        "simulator",
        tmp_path,
        Q4,
        "mode:=realtime",
        "wait_for_subscribers:=0",
        "-r:__node:=simulator_probe",
        "-r:/arm/joint_commands:=/probe/sim_commands",
        "-r:/joint_states:=/probe/sim_states",
        "-r:/clock:=/probe/clock",
        "-r:/arm/ee_pose:=/probe/ee_pose",
        log="sim_probe.log",
    )
    diag: dict[str, dict[str, str]] = {}
    states = []

    def on_diag(msg):
        for s in msg.status:
            diag[s.name] = {kv.key: kv.value for kv in s.values} | {"_message": s.message}

    ros_node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, VIEW_QOS)
    # the probe answers states only once its commands have a subscriber: this test
    ros_node.create_subscription(JointState, "/probe/joint_commands", lambda m: None, CONTROL_QOS)
    ros_node.create_subscription(
        JointState, "/joint_states", lambda m: states.append(m), CONTROL_QOS
    )
    pub_state = ros_node.create_publisher(JointState, "/probe/joint_states", CONTROL_QOS)
    pub_cmd = ros_node.create_publisher(JointState, "/probe/sim_commands", CONTROL_QOS)
    pub_sp = ros_node.create_publisher(JointTrajectory, "/arm/setpoint", CONTROL_QOS)
    try:
        assert sim.wait_for("starting"), sim.text()
        assert probe.wait_for("task stack"), probe.text()
        deadline = time.monotonic() + 15
        while not states and time.monotonic() < deadline:
            spin_for(ros_node, 0.1)
        now = states[-1].header.stamp.sec + states[-1].header.stamp.nanosec * 1e-9
        cases = {
            "state": [*malformed.joint_states(now), *malformed.joint_states_bad_stamps(now)],
            "command": [*malformed.commands(now), *malformed.commands_bad_stamps(now)],
            "setpoint": list(malformed.setpoints(now)),
        }
        deadline = time.monotonic() + 20  # discovery of the new publishers, both ways
        while time.monotonic() < deadline and not (
            pub_state.get_subscription_count() >= 1
            and pub_cmd.get_subscription_count() >= 1  # the probe simulator
            and pub_sp.get_subscription_count() >= 1
        ):
            spin_for(ros_node, 0.05)
        spin_for(ros_node, 0.5)
        # one good state first, so that "in the past" means something to the probe (stamped
        # 0.05 s: accepted even before the probe has seen a /clock); resent until it answered
        from arm_msgs_py.convert import joint_state_msg

        good = joint_state_msg(0.05, malformed.JOINTS, [0.1, 0.2, 0.3], [0.0, 0.0, 0.0], [])
        deadline = time.monotonic() + 20
        while (
            time.monotonic() < deadline
            and int(diag.get("arm/controller_probe", {}).get("ticks", 0)) < 1
        ):
            pub_state.publish(good)
            spin_for(ros_node, 0.5)
        assert int(diag["arm/controller_probe"]["ticks"]) == 1, diag
        # and one good command to the probe simulator (stamped 0: it starts its real time, or
        # ends a fault that began before it), then its fault after 1 s without one, at a time
        # after 0: from then on "in the past" is older than the state that fault began at. (The
        # probe may have faulted at t = 0 before the good command arrived: that fault is not it.)
        good_cmd = joint_state_msg(0.0, malformed.JOINTS, [], [], [0.0, 0.0, 0.0])

        def faults_at() -> list[float]:
            pattern = r"no command for [0-9.]+ s at t = ([0-9.]+) s"
            return [float(t) for t in re.findall(pattern, sim_probe.text())]

        def fault_after_start() -> bool:
            return any(t > 0.0 for t in faults_at())

        deadline = time.monotonic() + 20
        while "arm/simulator_probe" not in diag and time.monotonic() < deadline:
            spin_for(ros_node, 0.1)
        pub_cmd.publish(good_cmd)
        while time.monotonic() < deadline and not fault_after_start():
            if faults_at() and "controller is back" not in sim_probe.text():
                pub_cmd.publish(good_cmd)  # it faulted at t = 0 before the command landed
            spin_for(ros_node, 0.5)
        assert fault_after_start(), sim_probe.text()
        # the controller has matched the setpoint publisher once it counts a refused one (a
        # publisher that sees its reader may still be unknown to the reader's side, which then
        # drops what it sends): resent until it is counted
        primer = cases["setpoint"][0][1]
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and _rejected_setpoints(diag) < 1:
            pub_sp.publish(primer)
            spin_for(ros_node, 0.5)
        assert _rejected_setpoints(diag) >= 1, diag.get("arm/controller")
        spin_for(ros_node, 1.5)  # a diagnostic from after the fault: the counts to start from
        refused0 = _refused(diag["arm/simulator_probe"])
        setpoints0 = _rejected_setpoints(diag)  # the primers (some may still come in: >=)
        before = int(
            diag["arm/controller_probe"]["rejected_states"]
        )  # resent copies: not after the last
        for kind, pub in (("state", pub_state), ("command", pub_cmd), ("setpoint", pub_sp)):
            for _, msg in cases[kind]:
                pub.publish(msg)
                spin_for(ros_node, 0.003)
        spin_for(ros_node, 0.5)
        states.clear()  # from here on only the simulator publishes states

        def counted() -> bool:
            try:
                return (
                    _refused(diag["arm/simulator_probe"]) - refused0 >= len(cases["command"])
                    and int(diag["arm/controller_probe"]["rejected_states"]) - before
                    >= len(cases["state"])
                    and _rejected_setpoints(diag) - setpoints0 >= len(cases["setpoint"])
                )
            except KeyError:
                return False

        # the nodes publish diagnostics once a second; a busy node may still be working off the
        # burst (a real-time controller on a loaded 2-vCPU machine served its setpoint reader
        # more than 15 s late)
        deadline = time.monotonic() + 60
        spin_for(ros_node, 2.5)
        while not counted() and time.monotonic() < deadline:
            spin_for(ros_node, 0.5)
        sim_d, ctrl_d, probe_d = (
            diag["arm/simulator"],
            diag["arm/controller"],
            diag["arm/controller_probe"],
        )
        sim_probe_d = diag["arm/simulator_probe"]
        # (a probe without a controller is in its fault state: an old command is stale there)
        assert _refused(sim_probe_d) - refused0 >= len(cases["command"]), sim_probe_d
        assert int(probe_d["rejected_states"]) - before >= len(cases["state"]), probe_d
        assert int(ctrl_d["rejected_setpoints"]) - setpoints0 >= len(cases["setpoint"]), ctrl_d
        assert (
            sim.p.poll() is None
            and ctrl.p.poll() is None
            and probe.p.poll() is None
            and sim_probe.p.poll() is None
        )  # all keep running
        # the controller kept commanding: no fault, or (a starved machine: no command for
        # command_timeout of wall time) one that its next command ended
        faults = int(sim_d["command_faults"])
        assert faults == 0 or "controller is back: commands resumed" in sim.text(), sim_d
        # the simulator kept stepping, and only finite torques were ever integrated
        arr = np.array([[*m.position, *m.velocity, *m.effort] for m in states])
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in states]
        assert len(states) > 500 and np.all(np.diff(stamps) > 0)
        assert np.isfinite(arr).all()
        logs = ctrl.text() + sim.text() + probe.text() + sim_probe.text()
        for reason in (
            "must be finite",
            "unknown name",
            "from the future",
            "not after the last",
            "ahead of the state",
        ):
            assert reason in logs, reason
    finally:
        codes = stop_all(ctrl, sim, probe, sim_probe)
    assert codes == [0, 0, 0, 0]


def _refused(status: dict[str, str]) -> int:
    """The commands a simulator refused: rejected, or stale (answers to older states)."""
    return int(status["rejected_commands"]) + int(status["stale_commands"])


def _held(bag) -> float:
    data = read_bag(bag)
    return float(np.abs(data.q - data.q[0]).max())


def test_controller_killed_gives_the_safe_torque_and_resumes(tmp_path, ros_node):
    bag = tmp_path / "bag"
    rec = recorder(tmp_path, bag)
    ctrl = scenario_node("arm_control", "controller", tmp_path, Q4)
    sim = scenario_node(
        "arm_sim", "simulator", tmp_path, Q4, "command_timeout:=0.3", "wait_for_subscribers:=2"
    )
    ctrl2 = None
    try:
        assert sim.wait_for("starting"), sim.text()
        # mid-run: lockstep sim time starts with the controller's first answer
        assert wait_for_clock(ros_node, 0.1, timeout=60), sim.text()
        time.sleep(0.5)
        assert ctrl.stop(signal.SIGKILL) != 0
        assert sim.wait_for("applying the safe torque", timeout=90), sim.text()  # the lease
        time.sleep(1.0)  # the arm under the safe torque for a while
        ctrl2 = scenario_node("arm_control", "controller", tmp_path, Q4, log="controller2.log")
        assert sim.wait_for("controller is back", timeout=20), sim.text()
        time.sleep(0.3)
    finally:
        codes = stop_all(ctrl2, sim, rec, ctrl)
    assert codes[:3] == [0, 0, 0]
    # without a controller, gravity compensation plus damping held the arm where it was
    assert _held(bag) < 0.05


def test_simulator_killed_is_reported_by_the_controller(tmp_path):
    ctrl = scenario_node("arm_control", "controller", tmp_path, Q4, "state_timeout:=0.5")
    sim = scenario_node("arm_sim", "simulator", tmp_path, Q4)
    try:
        assert sim.wait_for("starting"), sim.text()
        time.sleep(0.5)
        sim.stop(signal.SIGKILL)
        assert ctrl.wait_for("simulator lost", timeout=10), ctrl.text()
        assert ctrl.p.poll() is None
    finally:
        codes = stop_all(ctrl, sim)
    assert codes[0] == 0


def test_missing_trajectory_node_from_the_start_holds_the_pose(tmp_path):
    bag = tmp_path / "bag"
    rec = recorder(tmp_path, bag)
    ctrl = scenario_node("arm_control", "controller", tmp_path, Q4)
    sim = scenario_node(
        "arm_sim", "simulator", tmp_path, Q4, "wait_for_subscribers:=2", "stop_time:=1.0"
    )
    try:
        assert sim.wait_for("stop_time 1 s reached", timeout=60), sim.text()
    finally:
        stop_all(ctrl, sim, rec)
    assert "applying the safe torque" not in sim.text()
    assert _held(bag) < 0.01  # it held the measured pose instead of jumping


def test_trajectory_killed_mid_run_holds_the_last_setpoint(tmp_path, ros_node):
    """The trajectory is killed half a second into a 20 s cubic (the simulator stops at
    3 s, so the kill is mid-way however fast the machine is): the controller waits once,
    then holds the last setpoint it got, at rest."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    bag = tmp_path / "bag"
    clock = []
    # this test listens to the states too: the simulator waits for it (wait_for_subscribers 4)
    ros_node.create_subscription(
        JointState,
        "/joint_states",
        lambda m: clock.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9),
        QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE),
    )
    # the recorder has the trajectory's writer matched before the run starts (the trajectory
    # is killed 0.5 s of sim time in: on a busy machine that can be before discovery ends)
    rec = recorder(tmp_path, bag, "[/joint_states, /arm/setpoint]", wait_for="[/arm/setpoint]")
    ctrl = scenario_node(
        "arm_control", "controller", tmp_path, Q4, "require_setpoint:=true", "setpoint_timeout:=0.2"
    )
    traj = scenario_node("arm_control", "trajectory", tmp_path, Q4, "times:=[0.0, 20.0]")
    sim = scenario_node(
        "arm_sim", "simulator", tmp_path, Q4, "wait_for_subscribers:=4", "stop_time:=3.0"
    )
    try:
        deadline = time.monotonic() + 60
        while not (clock and clock[-1] >= 0.5) and time.monotonic() < deadline:
            spin_for(ros_node, 0.005)
        traj.stop(signal.SIGKILL)
        assert ctrl.wait_for("no setpoint", timeout=30), ctrl.text()
        assert sim.wait_for("stop_time 3 s reached", timeout=120), sim.text()
    finally:
        stop_all(ctrl, sim, rec)
    assert "applying the safe torque" not in sim.text()
    data = read_bag(bag)
    theta_sp = data.setpoint["theta"]
    given = np.flatnonzero(np.isfinite(theta_sp[:, 0]))
    last = given[-1]  # the last setpoint the killed trajectory published
    assert 0.5 <= data.t[last] < 3.0 and last < len(data.t) - 1
    theta = data.q.sum(axis=1)
    after = data.t > data.t[last] + 0.5
    # it settled on the last setpoint's angle (well short of the 90 degrees of the cubic)
    assert abs(theta[-1] - theta_sp[last, 0]) < 0.02
    assert np.degrees(theta_sp[last, 0]) < 45.0
    assert np.ptp(theta[after]) < 0.05
    assert np.abs(data.qd[-1]).max() < 0.05


def _rejected_setpoints(diag: dict[str, dict[str, str]]) -> int:
    """The setpoints the controller refused, by its last diagnostics (0 before any)."""
    return int(diag.get("arm/controller", {}).get("rejected_setpoints", 0))
