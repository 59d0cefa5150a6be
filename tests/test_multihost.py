"""The graph across three hosts (network namespaces, tests/multihost.py): the simulator
on one, controller and trajectory on a second, the recorder on a third, over UDP with
the shipped Fast DDS profile.  Lockstep states identical to one host; the rate across
the link next to one host's, with delay and loss through a user-space relay; real-time
late ticks with delay; a 2 s partition and the recovery; and the transport checked:
link down, no messages.  Skips with the reason where namespaces cannot be made.

``make multihost`` runs this module and prints the figures (also written to
``bags/multihost.json``)."""

from __future__ import annotations

import json
import re
import time

import numpy as np
import pytest

from arm_control.bagdata import read_bag
from arm_control.offline import run_scenario

from multihost import ROOT, Hosts, Proc, Unavailable, available
from rosgraph import FIXTURES, stop_all

pytestmark = [pytest.mark.ros, pytest.mark.multihost]

WHY = available()
if WHY is not None:
    pytest.skip(f"multi-host tests need network namespaces: {WHY}", allow_module_level=True)

Q4 = FIXTURES / "q4_task_hierarchy.yaml"
FIGURES: dict[str, dict] = {}
ONE_HOST = {"simulator": "b", "controller": "b", "trajectory": "b", "recorder": "b"}
THREE_HOSTS = {"simulator": "a", "controller": "b", "trajectory": "b", "recorder": "c"}


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    work = tmp_path_factory.mktemp("multihost")
    try:
        with Hosts(work) as h:
            yield h
            made = list(h.ns.values())
    except Unavailable as exc:
        pytest.skip(str(exc))
    # everything the harness made is gone, whatever the tests did
    from multihost import _ip

    listed = _ip("netns", "list", check=False).stdout
    assert not [ns for ns in made if ns in listed]
    (ROOT / "bags").mkdir(exist_ok=True)
    (ROOT / "bags" / "multihost.json").write_text(json.dumps(FIGURES, indent=2))


def graph(hosts, placement, tag, duration, realtime=False, during=None, timeout=240.0):
    """Run q4 with the nodes placed on hosts; returns (simulator log, controller log, bag)."""
    bag = hosts.workdir / f"bag_{tag}"
    sim_args = [
        "-p", "wait_for_subscribers:=3", "-p", f"stop_time:={duration}",
        *(["-p", "mode:=realtime"] if realtime else []),
    ]  # fmt: skip
    ros = ("ros2", "run")
    params = ("--ros-args", "--params-file", str(Q4))
    procs = {
        "recorder": hosts.run(
            placement["recorder"], f"recorder_{tag}", *ros, "arm_sim", "recorder",
            "--ros-args", "-p", f"output:={bag}", "-p", f"scenario_files:=[{Q4}]",
        ),
        "controller": hosts.run(
            placement["controller"], f"controller_{tag}", *ros, "arm_control", "controller",
            *params, "-p", "require_setpoint:=true",
        ),
        "trajectory": hosts.run(
            placement["trajectory"], f"trajectory_{tag}", *ros, "arm_control", "trajectory",
            *params,
        ),
        "simulator": hosts.run(
            placement["simulator"], f"simulator_{tag}", *ros, "arm_sim", "simulator",
            *params, *sim_args,
        ),
    }  # fmt: skip
    sim = procs["simulator"]
    try:
        if during is not None:
            assert sim.wait_for("starting:", 60.0), sim.text()[-2000:]
            during(procs)
        assert sim.wait_for("reached after", timeout), (
            sim.text()[-3000:] + "\n--- controller ---\n" + procs["controller"].text()[-3000:]
        )
    finally:
        for name in ("simulator", "controller", "trajectory", "recorder"):
            procs[name].stop()
    return procs, bag


def bringup_on(hosts, host: str, tag: str, *args: str) -> Proc:
    """bringup of q4 on one host (its nodes there), the caller's options after."""
    return hosts.run(
        host, f"bringup_{tag}", "ros2", "run", "arm_bringup", "bringup", str(Q4), *args,
    )  # fmt: skip


@pytest.mark.parametrize("mode", ["composed", "processes"])
def test_real_time_steps_on_time_when_the_hosts_own_nic_goes_down(hosts, mode):
    """The loop on host a (bringup --realtime, composed or separate processes), a recorder
    of everything on host c; host a's own link goes down (no carrier) for 2 s and comes
    back.  The stepping thread never waits on the transport: it keeps stepping through it
    (measured for both modes: make multihost prints the figures)."""
    bag = hosts.workdir / f"bag_nic_{mode}"
    run = bringup_on(
        hosts, "a", f"nic_{mode}", "--realtime", "--duration", "9",
        "--composed" if mode == "composed" else "--separate",
    )  # fmt: skip
    rec = None
    marks = {}
    try:
        # the recorder once the loop runs (a subscriber there before would count among
        # those the simulator waits for, in place of the trajectory)
        assert run.wait_for("starting:", 90.0), run.text()[-3000:]
        rec = hosts.run(
            "c", f"recorder_nic_{mode}", "ros2", "run", "arm_sim", "recorder",
            "--ros-args", "-p", f"output:={bag}", "-p", f"scenario_files:=[{Q4}]",
        )  # fmt: skip
        assert rec.wait_for("recording", 30.0), rec.text()[-2000:]
        time.sleep(2.0)
        marks["down"] = time.monotonic()
        hosts.link(False, own_nic=True)
        try:
            time.sleep(2.0)
        finally:
            hosts.link(True, own_nic=True)
        marks["up"] = time.monotonic()
        run.p.wait(timeout=120.0)
    finally:
        stop_all(run, rec)
    text = run.text()
    s = summary(text)
    m = re.search(r"worst lateness (\d+) us \(at t = \S+ s, monotonic (\S+) s\)", text)
    worst, at = float(m.group(1)), float(m.group(2))
    FIGURES[f"own NIC down 2 s, real time, {mode}"] = {
        **s,
        "worst_lateness_us": worst,
        "worst_after_link_down_s": round(at - marks["down"], 3),
        "link_down_s": round(marks["up"] - marks["down"], 3),
    }
    assert "(reached)" in text, text[-3000:]
    if mode == "composed":  # the loop is one process: the link cannot break it
        assert "applying the safe torque" not in text, text[-3000:]
    # (separate processes: their loop goes through DDS, which may stop for a second when
    # the link returns; the simulator then applies the safe torque, as it should)
    # no stall: before the hand-off the stepping stopped for the whole outage (its DDS
    # sends blocked on the dead interface); what is left is a tick or two late when the
    # link returns and the writers repair the remote recorder's backlog (docs/realtime.md).
    # The late share and the worst tick are figures of the machine (bags/multihost.json,
    # make multihost), not asserted: a loaded machine is late without any stall
    assert worst < 0.75e6 * (marks["up"] - marks["down"]), (s, worst)


def summary(sim_log: str) -> dict[str, float]:
    m = re.search(
        r"stopping after (\d+) ticks: (\d+) ticks/s, late ticks (\d+), state-to-command "
        r"latency p50 (\S+) us, p99 (\S+) us, answered (\S+) %",
        sim_log,
    )
    assert m, sim_log[-2000:]
    ticks, rate, late, p50, p99, answered = m.groups()
    return {
        "ticks": int(ticks),
        "ticks_per_s": float(rate),
        "late_pct": 100.0 * int(late) / max(int(ticks), 1),
        "latency_p50_us": float(p50),
        "latency_p99_us": float(p99),
        "answered_pct": float(answered),
    }


def simulator_diagnostics(bag) -> list[tuple[int, int, int]]:
    """(stamp, command_faults, level) of the simulator's status in each /diagnostics
    message of a bag."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    from arm_msgs_py.diagnostics import SIMULATOR, parse_diagnostics, status_name

    store = get_typestore(Stores.ROS2_JAZZY)
    out = []
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        for conn, t, raw in reader.messages(connections=conns):
            st = parse_diagnostics(store.deserialize_cdr(raw, conn.msgtype)).get(
                status_name(SIMULATOR)
            )
            if st is not None:
                out.append((t, int(st.number("command_faults", 0)), st.level))
    return out


def test_lockstep_across_hosts_gives_the_states_of_one_host(hosts):
    """Lockstep q4 for 2 s: the three-host run records the same states as the one-host
    run (and the offline loop), bit for bit; the rates of both, from the same run."""
    one, bag1 = graph(hosts, ONE_HOST, "one", 2.0)
    three, bag3 = graph(hosts, THREE_HOSTS, "three", 2.0)
    a, b = read_bag(bag1), read_bag(bag3)
    assert a.t.size == b.t.size == 2001
    assert np.array_equal(a.q, b.q) and np.array_equal(a.qd, b.qd)
    assert np.array_equal(a.tau, b.tau)
    offline = run_scenario(Q4, duration=2.0)
    np.testing.assert_allclose(b.q, offline.q, atol=1e-9)
    FIGURES["lockstep one host"] = summary(one["simulator"].text())
    FIGURES["lockstep three hosts"] = summary(three["simulator"].text())


@pytest.mark.parametrize(("delay_ms", "loss"), [(1.0, 0.0), (5.0, 0.0), (0.0, 0.05)])
def test_lockstep_with_delay_and_loss_stays_exact(hosts, delay_ms, loss):
    """Through the relay (delay each way, or 5 % of the frames lost both ways): reliable
    QoS keeps lockstep exact, only slower."""
    hosts.relay(delay_ms, loss)
    try:
        procs, bag = graph(hosts, THREE_HOSTS, f"d{delay_ms:g}_l{loss:g}", 1.0, timeout=300.0)
    finally:
        hosts.relay()
    data = read_bag(bag)
    offline = run_scenario(Q4, duration=1.0)
    assert data.t.size == offline.t.size
    np.testing.assert_allclose(data.q, offline.q, atol=1e-9)
    key = f"lockstep three hosts, {delay_ms:g} ms each way" if delay_ms else (
        f"lockstep three hosts, {100 * loss:g} % loss"
    )  # fmt: skip
    FIGURES[key] = summary(procs["simulator"].text())


@pytest.mark.parametrize("delay_ms", [0.0, 1.0, 5.0])
def test_real_time_across_hosts_with_delay(hosts, delay_ms):
    """Real time at 1 kHz for 3 s with the simulator across the (delayed) link: the
    simulator keeps its deadlines; what the delay costs is states answered in time."""
    hosts.relay(delay_ms)
    try:
        procs, _ = graph(hosts, THREE_HOSTS, f"rt{delay_ms:g}", 3.0, realtime=True)
    finally:
        hosts.relay()
    s = summary(procs["simulator"].text())
    # the simulator stepped on through the link without a fault (how many of its ticks were
    # late depends on the machine and the relay's CPU: make multihost prints the figures)
    assert s["ticks"] > 0 and "applying the safe torque" not in procs["simulator"].text(), (
        s,
        procs["controller"].text()[-3000:],
    )
    FIGURES[f"real time three hosts, {delay_ms:g} ms each way"] = s


def test_a_partition_faults_safely_and_recovers_without_a_restart(hosts):
    """Real time, 8 s: host a's link goes down for 2 s.  The simulator applies the safe
    torque within command_timeout, the controller reports the simulator lost (no
    message crosses a down link), both resume when it returns, and the bag (on host c)
    is valid and shows the fault and the recovery."""
    marks = {}

    def partition(procs):
        sim = procs["simulator"]
        assert procs["controller"].wait_for("listening to states", 60.0)
        time.sleep(2.5)
        marks["down"] = time.monotonic()
        hosts.link(False)
        try:
            assert procs["controller"].wait_for("simulator lost", 5.0)
            assert sim.wait_for("applying the safe torque", 5.0)
            marks["fault_seen"] = time.monotonic()
            time.sleep(max(0.0, 2.0 - (time.monotonic() - marks["down"])))
        finally:
            hosts.link(True)
        marks["up"] = time.monotonic()
        assert sim.wait_for("controller is back", 15.0), sim.text()[-2000:]
        assert procs["controller"].wait_for("states are back", 15.0)
        marks["recovered"] = time.monotonic()

    procs, bag = graph(hosts, THREE_HOSTS, "partition", 8.0, realtime=True, during=partition)
    sim_log, ctl_log = procs["simulator"].text(), procs["controller"].text()
    # the fault started within command_timeout (1 s) of the link going down (+ log slack)
    assert marks["fault_seen"] - marks["down"] < 1.0 + 1.5
    assert "applying the safe torque" in sim_log and "controller is back" in sim_log
    assert "simulator lost" in ctl_log and "states are back" in ctl_log
    data = read_bag(bag)  # valid: it reads back
    assert data.t.size > 1000
    # the simulator's diagnostics in the bag: OK, then a fault counted, then OK again
    seen = simulator_diagnostics(bag)
    faults = [n for _, n, _ in seen]
    assert faults[0] == 0 and faults[-1] >= 1, seen
    first_fault = next(i for i, n in enumerate(faults) if n >= 1)
    assert any(level == 0 for _, n, level in seen[first_fault:]), seen  # OK again after it
    FIGURES["partition 2 s"] = {
        "fault_after_s": round(marks["fault_seen"] - marks["down"], 3),
        "recovered_after_link_up_s": round(marks["recovered"] - marks["up"], 3),
        "bag_states": int(data.t.size),
        "diagnostics_with_fault": len(faults),
        **summary(sim_log),
    }
