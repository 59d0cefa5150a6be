"""The graph's protocols as pure cores, with no process and no ROS: the simulator's
stepping (start, lockstep, fault, resume, stale and early commands, real-time hold,
stop), the trajectory's publishing schedule and the controller's handshake, each on
a fake wall clock; and the offline runner's fault drill."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from arm_control.control_loop import FUTURE_TOLERANCE_NS, ControlLoop
from arm_control.controller import Controller
from arm_control.schedule import (
    CLOCK_DRIVEN_AFTER_STEPS,
    RESYNC_AFTER_FAR_CLOCKS,
    SetpointSchedule,
)
from arm_control.setpoint_buffer import SetpointBuffer
from arm_control.setpoints import SetpointGenerator, measured_start
from arm_control.trajectories import Trajectory
from arm_msgs_py import diagnostics as diag
from arm_msgs_py.reference import Reference
from arm_sim.physics import ArmPhysics
from arm_sim.simulator_params import SIMULATOR
from arm_sim.stepping import PROTOCOL_PARAMS, SteppingCore

from conftest import seed_arm

SIM_DEFAULTS = SIMULATOR.check({})

MS = 1_000_000  # ns


class Clock:
    """A wall clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class SimOut:
    """Records what the stepping core asks of its transport."""

    def __init__(self) -> None:
        self.states: list[tuple[int, int]] = []
        self.stepping_calls: list[bool] = []
        self.logs: list[tuple[str, str]] = []

    @property
    def stepping_on(self) -> bool:
        return bool(self.stepping_calls) and self.stepping_calls[-1]

    def state(self, stamp_ns, ticks):
        self.states.append((stamp_ns, ticks))

    def stepping(self, on):
        self.stepping_calls.append(on)

    def log(self, level, message, every_tick=False):
        self.logs.append((level, message))


def make_core(lockstep=True, **kw):
    physics = ArmPhysics(seed_arm(), dt=1e-3, substeps=2)
    physics.reset([0.3, -0.2, 0.1])
    out, clock = SimOut(), Clock()
    # the simulator table's values, but no wall-clock start delay unless a test asks
    protocol = {k: SIM_DEFAULTS[k] for k in PROTOCOL_PARAMS} | {"start_delay": 0.0} | kw
    core = SteppingCore(physics, out, lockstep=lockstep, clock=clock, **protocol)
    return core, out, clock


def started(lockstep=True, **kw):
    core, out, clock = make_core(lockstep, **kw)
    core.watch(ready=True)
    assert core.started
    return core, out, clock


TAU = np.array([1.0, 0.5, 0.2])


# ----------------------------------------------------------------- stepping core
def test_start_waits_for_ready_and_the_start_delay():
    core, out, clock = make_core(start_delay=0.25)
    core.watch(ready=False)
    clock.now += 1.0
    core.watch(ready=False)
    assert not core.started and out.states == []
    core.watch(ready=True)  # ready from now
    clock.now += 0.2
    core.watch(ready=True)
    assert not core.started
    clock.now += 0.06
    core.watch(ready=True)
    assert core.started and out.states == [(0, 0)]  # the state for t_0 goes out
    assert out.stepping_calls == []  # lockstep: no wall-clock stepping


def test_ready_lost_before_the_delay_starts_the_wait_again():
    core, out, clock = make_core(start_delay=0.25)
    core.watch(ready=True)
    clock.now += 0.2
    core.watch(ready=False)
    clock.now += 0.1
    core.watch(ready=True)
    assert not core.started


def test_lockstep_steps_once_per_command_of_the_current_state():
    core, out, clock = started()
    assert core.command(0, TAU) is None
    assert out.states[-1] == (MS, 1) and core.stats.ticks == 1
    np.testing.assert_array_equal(core.physics.tau_applied, TAU)
    assert core.command(MS, 2 * TAU) is None
    assert core.stats.ticks == 2 and core.stats.answered == 2 and core.stats.published == 3


def test_a_command_ahead_of_the_state_or_older_than_the_last_is_rejected():
    core, out, clock = started()
    core.command(0, TAU)
    reason = core.command(5 * MS, TAU)
    assert "ahead of the state" in reason
    core.command(MS, TAU)
    reason = core.command(0, TAU)
    assert "older than the last command" in reason
    assert core.stats.rejected == 2 and core.stats.ticks == 2


def test_a_controller_gone_in_lockstep_is_a_fault_with_the_safe_torque():
    """Lockstep faults when the controller leaves the graph (DDS says so), never on a
    wait alone; the fault steps with g(q) - D qd on the wall clock."""
    core, out, clock = started(command_timeout=1.0, safe_damping=2.0)
    core.command(0, TAU)
    clock.now += 0.9
    core.watch(controller=False)  # gone: a fault at once, whatever the wait
    assert core.fault and core.stats.faults == 1 and core.fault_ns == MS
    assert out.stepping_on and out.logs[-1][0] == "error"
    assert "the controller is gone" in out.logs[-1][1]
    ph = core.physics
    q, qd = ph.q.copy(), ph.qd.copy()
    core.realtime_tick()
    # g(q) - D qd, computed here from the potential energy's gradient (independently)
    h = 1e-6
    grad = np.array(
        [
            (ph.arm.potential_energy(q + h * e) - ph.arm.potential_energy(q - h * e)) / (2 * h)
            for e in np.eye(3)
        ]
    )
    np.testing.assert_allclose(ph.tau_applied, grad - 2.0 * qd, atol=1e-6)
    assert core.stats.ticks == 2


def test_lockstep_waits_for_a_controller_that_is_there_however_long_it_takes():
    """Sim time runs on the answers: a first answer or a later one slower than
    command_timeout (a loaded machine) is waited for, said once a wait, and the run
    then steps as it would have: no fault, no real-time step."""
    core, out, clock = started(command_timeout=1.0)
    for _ in range(5):
        clock.now += 1.1
        core.watch(controller=False)  # not seen yet at the start: no fault either
        core.watch()
    assert not core.fault and core.stats.faults == 0 and not out.stepping_on
    assert sum("first answer while it is there" in m for _, m in out.logs) == 1
    assert core.command(0, TAU) is None
    assert core.stats.ticks == 1 and out.states[-1] == (MS, 1)
    for _ in range(5):
        clock.now += 1.1
        core.watch()
    assert not core.fault and core.stats.ticks == 1 and not out.stepping_on
    assert sum("answer while it is there" in m for _, m in out.logs) == 2
    assert core.command(MS, TAU) is None and core.stats.ticks == 2


def test_no_command_for_the_timeout_in_real_time_is_a_fault():
    core, out, clock = started(lockstep=False, command_timeout=1.0)
    core.command(0, TAU)
    clock.now += 0.9
    core.watch()
    assert not core.fault
    clock.now += 0.2
    core.watch()
    assert core.fault and core.stats.faults == 1
    assert "no command for 1 s" in out.logs[-1][1]


def test_a_stale_answer_does_not_end_a_fault_and_a_fresh_one_resumes_lockstep():
    core, out, clock = started(command_timeout=1.0)
    core.command(0, TAU)  # now at t = 1 ms, waiting for its command
    clock.now += 1.5
    core.watch(controller=False)
    assert core.fault and core.fault_ns == MS
    for _ in range(5):
        core.realtime_tick()  # the fault steps on in real time
    assert core.stamp_ns == 6 * MS
    # a dead controller's answer to a state from before the fault, still queued: stale
    assert core.command(0, TAU) is None
    assert core.fault and core.stats.stale == 1
    # the controller answers a state from within the fault: that ends it, and the
    # answer steps the current state at once
    ticks = core.stats.ticks
    assert core.command(3 * MS, TAU) is None
    assert not core.fault and core.stats.ticks == ticks + 1
    np.testing.assert_array_equal(core.physics.tau_applied, TAU)
    assert out.stepping_calls[-1] is False
    assert ("info", "controller is back: commands resumed") in out.logs
    # a tick that raced the resume does nothing in lockstep
    core.realtime_tick()
    assert core.stats.ticks == ticks + 1
    # further answers to states before the current one are stale, not applied
    assert core.command(5 * MS, TAU) is None
    assert core.stats.stale == 2 and core.stats.ticks == ticks + 1
    # and lockstep goes on with the current state's command
    core.command(core.stamp_ns, TAU)
    assert core.stats.ticks == ticks + 2 and core.stats.faults == 1


def test_real_time_holds_the_latest_command_and_faults_when_it_stops():
    core, out, clock = started(lockstep=False, command_timeout=0.5)
    assert not out.stepping_on  # the arm holds until the first command...
    core.realtime_tick()
    assert core.stats.ticks == 0
    core.command(0, TAU)
    assert out.stepping_on  # ...which starts real time on the wall clock
    for _ in range(3):
        clock.now += 1e-3
        core.realtime_tick()
        np.testing.assert_array_equal(core.physics.tau_applied, TAU)  # held
    assert core.stats.ticks == 3
    clock.now += 0.6  # no command since
    core.realtime_tick()
    assert core.stats.ticks == 3  # no step on a stale command...
    core.watch()
    assert core.fault  # ...the watch declares the fault
    core.realtime_tick()
    assert core.stats.ticks == 4
    assert core.command(core.stamp_ns, 2 * TAU) is None  # back
    assert not core.fault and core.stats.ticks == 4  # real time: the next tick applies it
    core.realtime_tick()
    np.testing.assert_array_equal(core.physics.tau_applied, 2 * TAU)


def test_real_time_without_any_command_faults_and_steps_with_the_safe_torque():
    core, out, clock = started(lockstep=False, command_timeout=0.5)
    clock.now += 0.6
    core.watch()
    assert core.fault and out.stepping_on  # the fault steps, on the wall clock
    core.realtime_tick()
    assert core.stats.ticks == 1
    ph = core.physics
    assert np.all(np.isfinite(ph.tau_applied)) and np.any(ph.tau_applied != 0.0)


def test_it_holds_at_the_stop_time():
    core, out, clock = started(stop_time=0.003)
    for k in range(3):
        core.command(k * MS, TAU)
    assert core.stats.ticks == 3 and not core.stopped
    core.command(3 * MS, TAU)
    assert core.stopped and core.stats.ticks == 3 and core.physics.t == pytest.approx(0.003)
    core.realtime_tick()
    core.watch()
    assert core.stats.ticks == 3 and core.status() == "stopped"


def test_the_lock_hands_the_state_over_between_threads():
    """Commands from one thread, real-time ticks from another: every step publishes
    exactly one state, and the physics stepped as often as the core counted."""
    core, out, clock = started(lockstep=False, command_timeout=1e9)
    stop = threading.Event()

    def ticks():
        while not stop.is_set():
            core.realtime_tick()

    th = threading.Thread(target=ticks)
    th.start()
    try:
        for _ in range(3000):
            with core.lock:
                stamp = core.stamp_ns
            core.command(stamp, TAU)
    finally:
        stop.set()
        th.join(10)
    s = core.stats
    assert s.published == s.ticks + 1 == len(out.states)
    assert core.physics.steps == s.ticks
    stamps = [st for st, _ in out.states]
    assert stamps == sorted(set(stamps))  # each state once, in order


# ------------------------------------------------------------ trajectory schedule
class TrajOut:
    def __init__(self) -> None:
        self.setpoints: list[tuple[int, Reference]] = []
        self.logs: list[tuple[str, str]] = []

    def setpoint(self, stamp_ns, ref):
        self.setpoints.append((stamp_ns, ref))

    def log(self, level, message, every_tick=False):
        self.logs.append((level, message))

    @property
    def stamps(self):
        return [s for s, _ in self.setpoints]


def schedule(coords=("x", "y"), lookahead=4, stop_time=0.0):
    traj = Trajectory(coords, [0.0, 1.0], [[0.0] * len(coords), [1.0] * len(coords)])
    out = TrajOut()
    arm = seed_arm()
    sch = SetpointSchedule(
        SetpointGenerator(traj, True),
        out,
        lookahead=lookahead,
        measure=lambda q: measured_start(arm, q),
        stop_time=stop_time,
    )
    return sch, out


Q0 = np.array([0.1, 0.2, 0.3])


def test_the_start_is_the_first_states_pose_by_the_arms_kinematics():
    """One message starts it: the first state's joint angles, and the end effector
    where the assignment's three 1 m links put it (written out here, not the model's code)."""
    sch, out = schedule(coords=("theta", "x", "y"))
    sch.state(0, Q0)
    assert sch.started
    stamp, ref = out.setpoints[0]
    assert stamp == 0
    phi = np.cumsum(Q0)
    np.testing.assert_allclose(
        ref.position, [phi[-1], np.cos(phi).sum(), np.sin(phi).sum()], atol=1e-12
    )
    np.testing.assert_array_equal(ref.velocity, 0.0)  # from rest
    sch.state(MS, Q0 + 0.5)  # a later state does not move the start
    np.testing.assert_allclose(out.setpoints[0][1].position[1], np.cos(phi).sum(), atol=1e-12)


def test_the_start_refuses_a_state_of_another_arm():
    sch, _ = schedule(coords=("x",))
    with pytest.raises(ValueError, match="expected 3 joint angles"):
        sch.state(0, np.zeros(2))
    assert not sch.started


def test_joint_coordinates_start_from_the_measured_angles():
    sch, out = schedule(coords=("joint2",))
    sch.state(0, Q0)
    assert sch.started
    assert out.setpoints[0][1].position[0] == pytest.approx(0.2)


def test_it_learns_the_period_and_keeps_lookahead_periods_published():
    sch, out = schedule(coords=("joint1",))
    sch.state(0, Q0)
    sch.state(MS)  # the period is 1 ms now
    assert sch.dt_ns == MS
    assert out.stamps == [0, *[k * MS for k in range(1, 6)]]  # up to t + 4 periods
    sch.state(2 * MS)  # 3 ahead is enough: no burst (bursts of half the lookahead)
    assert out.stamps[-1] == 5 * MS
    sch.state(3 * MS)
    assert out.stamps[-1] == 5 * MS  # 2 periods ahead still: no burst yet
    sch.state(4 * MS)
    assert out.stamps[-1] == 8 * MS
    assert out.stamps == sorted(set(out.stamps))


def test_a_period_told_ahead_publishes_the_whole_lookahead_at_the_start():
    """The simulator's control_period (its configuration) before the first state: the
    start publishes t_0 .. t_0 + lookahead at once, as a real-time loop needs them."""
    sch, out = schedule(coords=("joint1",))
    sch.period(MS)
    sch.state(0, Q0)
    assert out.stamps == [k * MS for k in range(5)]
    sch.state(MS)  # the states agree: nothing new until the burst is due
    assert out.stamps[-1] == 4 * MS


def test_a_period_told_after_the_start_fills_the_lookahead_then():
    sch, out = schedule(coords=("joint1",))
    sch.state(0, Q0)
    assert out.stamps == [0]
    sch.period(MS)
    assert out.stamps == [k * MS for k in range(5)]


def test_a_wrong_period_told_ahead_gives_way_to_the_states():
    sch, out = schedule(coords=("joint1",))
    sch.period(10 * MS)
    sch.state(0, Q0)
    sch.state(MS)  # the states' step is smaller: it wins
    assert sch.dt_ns == MS
    assert {2 * MS, 3 * MS, 4 * MS, 5 * MS} <= set(out.stamps)


def test_a_shorter_step_republishes_on_the_finer_grid():
    sch, out = schedule(coords=("joint1",))
    sch.state(0, Q0)
    sch.state(10 * MS)  # a start that waited: 10 ms looks like the period
    sch.state(11 * MS)  # the real period
    assert sch.dt_ns == MS
    assert {12 * MS, 13 * MS, 14 * MS, 15 * MS} <= set(out.stamps)


def test_it_moves_to_clock_driven_publishing_and_a_dropped_clock_does_not_widen_bursts():
    sch, out = schedule(coords=("joint1",), lookahead=4)
    sch.state(0, Q0)
    for k in range(1, CLOCK_DRIVEN_AFTER_STEPS + 1):
        sch.state(k * MS)
    assert sch.wants_states
    now = CLOCK_DRIVEN_AFTER_STEPS * MS
    sch.clock(now)
    sch.clock(now + 10 * MS)  # /clock every 10 periods
    assert sch.clock_driven and not sch.wants_states
    assert out.stamps[-1] == now + 10 * MS + 20 * MS  # 2 intervals ahead
    sch.clock(now + 30 * MS)  # one /clock missed: the interval stays 10
    assert sch.clock_interval == 10
    assert out.stamps[-1] == now + 30 * MS + 20 * MS
    assert out.stamps == sorted(set(out.stamps))


def test_another_graphs_clock_on_the_domain_drives_nothing():
    """A stray simulator's /clock, seconds ahead of this graph's time, publishes no
    setpoint at its times and does not move the schedule; this graph's clock still does."""
    sch, out = schedule(coords=("joint1",), lookahead=4)
    sch.clock(9_000 * MS)  # the stray's, before this graph's first state: not taken
    assert sch.last_clock_ns is None
    sch.state(0, Q0)
    for k in range(1, CLOCK_DRIVEN_AFTER_STEPS + 1):
        sch.state(k * MS)
    now = CLOCK_DRIVEN_AFTER_STEPS * MS
    sch.clock(now)
    sch.clock(now + 10 * MS)
    last = out.stamps[-1]
    sch.clock(now + 7_000 * MS)  # the stray's, 7 s ahead: ignored
    sch.clock(now + 5_000 * MS)
    assert out.stamps[-1] == last and sch.last_clock_ns == now + 10 * MS
    sch.clock(now + 20 * MS)  # this graph's next one
    assert out.stamps[-1] == now + 20 * MS + 20 * MS
    assert out.stamps == sorted(set(out.stamps))


def clock_driven():
    """A schedule driven by /clock every 10 periods from ``now`` (states before it)."""
    sch, out = schedule(coords=("joint1",), lookahead=4)
    sch.state(0, Q0)
    for k in range(1, CLOCK_DRIVEN_AFTER_STEPS + 1):
        sch.state(k * MS)
    now = CLOCK_DRIVEN_AFTER_STEPS * MS
    sch.clock(now)
    sch.clock(now + 10 * MS)
    assert sch.clock_driven
    return sch, out, now


def test_a_trajectory_stopped_a_while_takes_its_graphs_time_again_from_the_states():
    """A trajectory driven by /clock that was stopped for 3 s finds every /clock over 1 s
    from the last one it took.  It must not take them for another graph's forever (no
    setpoint again for the rest of the run): after RESYNC_AFTER_FAR_CLOCKS of them in a
    row it listens to the states, and their time brings the clock back."""
    sch, out, now = clock_driven()
    back = now + 3_000 * MS  # the clock when it runs again
    for k in range(RESYNC_AFTER_FAR_CLOCKS - 1):
        sch.clock(back + 10 * k * MS)
    assert sch.clock_driven and out.stamps[-1] == now + 30 * MS  # not yet: one may be a stray
    sch.clock(back + 10 * RESYNC_AFTER_FAR_CLOCKS * MS)
    assert sch.wants_states and not sch.clock_driven
    assert any("listening to the states again" in m for _, m in out.logs)
    t = back + 300 * MS
    sch.state(t)  # this graph's state: its setpoints again, from its own time
    assert out.stamps[-1] == t + 4 * MS and t in out.stamps
    sch.clock(t + 1 * MS)
    sch.clock(t + 11 * MS)  # near the states' time: /clock drives it again
    assert sch.clock_driven and out.stamps[-1] == t + 11 * MS + 20 * MS
    assert out.stamps == sorted(set(out.stamps))


def test_a_strays_clock_between_this_graphs_never_makes_it_lose_its_time():
    sch, out, now = clock_driven()
    for k in range(2, 3 * RESYNC_AFTER_FAR_CLOCKS):
        sch.clock(now + 10 * k * MS)  # this graph's
        for _ in range(RESYNC_AFTER_FAR_CLOCKS - 1):
            sch.clock(now + 9_000 * MS + k * MS)  # a stray's, as many as can be
    assert sch.clock_driven
    assert out.stamps[-1] == now + 10 * (3 * RESYNC_AFTER_FAR_CLOCKS - 1) * MS + 20 * MS


def test_nothing_is_published_past_the_stop_time():
    sch, out = schedule(coords=("joint1",), stop_time=0.003)
    sch.state(0, Q0)
    for k in range(1, 10):
        sch.state(k * MS)
    assert out.stamps[-1] == 3 * MS
    assert sum("stop_time" in m for _, m in out.logs) == 1


# -------------------------------------------------------------- controller loop
class CtlOut:
    def __init__(self) -> None:
        self.commands: list[tuple[int, object]] = []
        self.logs: list[tuple[str, str]] = []

    def command(self, stamp_ns, out, tick):
        self.commands.append((stamp_ns, out))

    def resend(self, stamp_ns, tau):
        self.commands.append((stamp_ns, tau))

    def log(self, level, message, every_tick=False):
        self.logs.append((level, message))


def make_loop(expected=True, timeout=0.5, wait="timeout"):
    controller = Controller.from_params(
        {
            "arm.link_lengths": [1.0, 1.0, 1.0],
            "arm.link_masses": [1.0, 1.0, 1.0],
            "arm.com_fractions": [0.5, 0.5, 0.5],
            "arm.link_inertias": [1 / 12] * 3,
            "task_stack": ["joint"],
        }
    )
    out, clock = CtlOut(), Clock()
    published = [expected]  # a setpoint publisher is there (a test may take it away)
    loop = ControlLoop(
        controller,
        SetpointBuffer(timeout, wait),
        out,
        state_timeout=1.0,
        expected=lambda: published[0],
        clock=clock,
    )
    loop.published = published
    return loop, out, clock


QD = np.zeros(3)


def joint_ref(value):
    return Reference(("joint1", "joint2", "joint3"), np.full(3, value), np.zeros(3), np.zeros(3))


def test_a_state_with_its_setpoint_is_answered_at_once_with_it():
    loop, out, clock = make_loop()
    loop.setpoint(0, joint_ref(0.5))
    assert loop.state(0, Q0, QD, clock_ns=0) is None
    stamp, res = out.commands[0]
    assert stamp == 0
    # the joint task's error is the setpoint minus the state: it used this setpoint
    np.testing.assert_allclose(res.result.columns()[0], 0.5 - Q0)


def test_a_state_waits_for_its_setpoint_which_then_answers_it():
    loop, out, clock = make_loop()
    loop.state(0, Q0, QD, clock_ns=0)
    assert out.commands == [] and loop.pending is not None
    clock.now += 0.1
    loop.watch()
    assert out.commands == []
    loop.setpoint(0, joint_ref(0.4))
    assert out.commands[0][0] == 0
    np.testing.assert_allclose(out.commands[0][1].result.columns()[0], 0.4 - Q0)


def test_a_lost_trajectory_is_waited_for_once_then_the_last_setpoint_is_held_at_rest():
    loop, out, clock = make_loop(timeout=0.5)
    ref = Reference(("joint1", "joint2", "joint3"), np.full(3, 0.4), np.ones(3), np.ones(3))
    loop.setpoint(0, ref)
    loop.state(0, Q0, QD, clock_ns=0)
    loop.state(MS, Q0, QD, clock_ns=MS)  # no setpoint for it: waits
    assert len(out.commands) == 1
    clock.now += 0.6
    loop.watch()
    assert len(out.commands) == 2 and loop.counts[diag.SETPOINT_WAITS_TIMED_OUT] == 1
    assert any("no setpoint for t = 0.001000 s" in m for _, m in out.logs)
    # held at rest: the joint task's desired acceleration is the PD of the error alone
    loop.state(2 * MS, Q0, QD, clock_ns=2 * MS)  # no more waiting: answered at once
    assert len(out.commands) == 3
    loop.setpoint(3 * MS, joint_ref(0.1))
    assert ("info", "setpoints are back") in out.logs


def test_states_faster_than_the_timeout_wait_it_out_once_not_each():
    """Real time, a trajectory that stopped publishing (or fell behind): every state
    comes 1 ms after the last, long before the 0.5 s timeout, and answers the one before
    with what is there.  The wait runs from the first of them: after 0.5 s the states
    are answered at once, in their own period, not each one a period late for ever."""
    loop, out, clock = make_loop(timeout=0.5)
    loop.setpoint(0, joint_ref(0.4))
    loop.state(0, Q0, QD, clock_ns=0)
    late = 0
    for k in range(1, 800):
        before = len(out.commands)
        loop.state(k * MS, Q0, QD, clock_ns=k * MS)
        late += len(out.commands) == before or out.commands[-1][0] != k * MS
        clock.now += 0.001
    assert loop.counts[diag.SETPOINT_WAITS_TIMED_OUT] == 1
    assert 490 <= late <= 510, late  # the first 0.5 s waited, then answered at once
    assert [s for s, _ in out.commands] == list(range(0, 799 * MS + 1, MS))
    for k in range(800, 810):  # a trajectory behind: old setpoints end each give-up
        loop.setpoint((k - 500) * MS, joint_ref(0.3))
        loop.state(k * MS, Q0, QD, clock_ns=k * MS)
        assert out.commands[-1][0] == k * MS  # at once still
    assert loop.counts[diag.SETPOINT_WAITS_TIMED_OUT] == 1  # one run of them: said once
    assert sum("no setpoint for t" in m for _, m in out.logs) == 1
    loop.setpoint(810 * MS, joint_ref(0.2))  # the trajectory is back: its own again
    loop.state(810 * MS, Q0, QD, clock_ns=810 * MS)
    np.testing.assert_allclose(out.commands[-1][1].result.columns()[0], 0.2 - Q0)
    loop.state(811 * MS, Q0, QD, clock_ns=811 * MS)  # and waits for the next one again
    assert out.commands[-1][0] == 810 * MS


def test_lockstep_waits_for_a_setpoint_while_the_trajectory_is_there():
    """setpoint_wait while_published (lockstep): a trajectory slowed by a loaded machine
    never makes the controller hold; each wait past the timeout is said once; a
    trajectory gone from the graph is given up at once and counted."""
    loop, out, clock = make_loop(timeout=0.5, wait="while_published")
    loop.state(0, Q0, QD, clock_ns=0)
    for _ in range(5):
        clock.now += 0.6
        loop.watch()
    assert out.commands == [] and loop.counts[diag.SETPOINT_WAITS_TIMED_OUT] == 0
    said = "waiting for it while the trajectory is there"
    assert sum(said in m for _, m in out.logs) == 1
    loop.setpoint(0, joint_ref(0.4))
    assert [s for s, _ in out.commands] == [0]
    np.testing.assert_allclose(out.commands[0][1].result.columns()[0], 0.4 - Q0)
    loop.state(MS, Q0, QD, clock_ns=MS)  # later: waited for again, said again
    clock.now += 60.0
    loop.watch()
    assert len(out.commands) == 1 and sum(said in m for _, m in out.logs) == 2
    loop.published[0] = False  # the trajectory died: DDS took its publisher away
    loop.watch()
    assert len(out.commands) == 2 and loop.counts[diag.SETPOINT_WAITS_TIMED_OUT] == 1
    assert any("the setpoint publisher is gone" in m for _, m in out.logs)
    loop.state(2 * MS, Q0, QD, clock_ns=2 * MS)  # no publisher: answered at once
    assert len(out.commands) == 3 and loop.counts[diag.SETPOINT_WAITS_TIMED_OUT] == 1


def test_the_last_state_again_is_answered_again_with_the_same_torque():
    """A lockstep simulator sends its waiting state again (a sample lost on the way):
    the answer goes again, the same torque, no new tick; still waiting, nothing yet."""
    loop, out, clock = make_loop()
    loop.setpoint(0, joint_ref(0.4))
    loop.state(0, Q0, QD, clock_ns=0)
    assert loop.state(0, Q0, QD, clock_ns=0) is None
    (s0, first), (s1, again) = out.commands
    assert s0 == s1 == 0 and again is first.tau and loop.counts[diag.TICKS] == 1
    assert loop.counts[diag.REJECTED_STATES] == 0
    loop.state(MS, Q0, QD, clock_ns=MS)  # waits for its setpoint
    loop.state(MS, Q0, QD, clock_ns=MS)
    assert len(out.commands) == 2 and loop.pending is not None


def test_a_newer_state_answers_the_waiting_one_at_once():
    loop, out, clock = make_loop()
    loop.setpoint(0, joint_ref(0.3))
    loop.state(MS, Q0, QD, clock_ns=MS)  # waits for its own
    loop.state(2 * MS, Q0, QD, clock_ns=2 * MS)
    assert [s for s, _ in out.commands] == [MS]  # the older one, with what was there
    assert loop.pending[0] == 2 * MS


def test_old_and_future_states_are_rejected_and_counted():
    loop, out, clock = make_loop(expected=False)
    loop.state(5 * MS, Q0, QD, clock_ns=5 * MS)
    assert "not after the last state" in loop.state(4 * MS, Q0, QD, clock_ns=5 * MS)
    future = 5 * MS + FUTURE_TOLERANCE_NS + MS
    assert "from the future" in loop.state(future, Q0, QD, clock_ns=5 * MS)
    assert loop.counts[diag.REJECTED_STATES] == 2 and len(out.commands) == 1


def test_without_a_setpoint_publisher_it_never_waits():
    loop, out, clock = make_loop(expected=False)
    loop.state(0, Q0, QD, clock_ns=0)
    assert len(out.commands) == 1  # the tasks hold their own values
    assert out.commands[0][1].held == ("joint",)


def test_the_simulator_is_reported_lost_and_back():
    loop, out, clock = make_loop(expected=False)
    loop.state(0, Q0, QD)
    clock.now += 1.5
    loop.watch()
    assert loop.simulator_lost and out.logs[-1][0] == "error"
    loop.watch()
    assert sum(level == "error" for level, _ in out.logs) == 1  # once
    loop.state(MS, Q0, QD)
    assert not loop.simulator_lost and out.logs[-1] == ("info", "states are back: commanding again")


def test_a_simulator_holding_at_its_stop_time_is_said_at_info_never_lost():
    """The simulator said it holds at 2 ms (its configuration's stop_time): no state after
    its state of 2 ms is a planned end, said once at INFO; before it, silence is a loss."""
    loop, out, clock = make_loop(expected=False)
    loop.simulator_stops_at(0.002)
    loop.state(0, Q0, QD)
    clock.now += 1.5
    loop.watch()
    assert loop.simulator_lost and out.logs[-1][0] == "error"  # stopped early: lost
    loop.state(MS, Q0, QD)
    loop.state(2 * MS, Q0, QD)
    clock.now += 1.5
    loop.watch()
    loop.watch()
    held = [m for level, m in out.logs if "holding at stop_time 0.002 s" in m]
    assert len(held) == 1 and out.logs[-1] == ("info", held[0])
    assert sum(level == "error" for level, _ in out.logs) == 1
    loop.simulator_stops_at(0.0)  # no stop time (or a later one): it steps on
    loop.state(3 * MS, Q0, QD)
    assert not loop.simulator_lost and not loop.simulator_holding


def test_a_simulator_that_sends_its_state_again_is_not_lost():
    """A lockstep simulator waiting for its answer sends the same state once a second: it
    is there (no "simulator lost"), and a lost one that sends it again is back."""
    loop, out, clock = make_loop()  # a setpoint expected: the state waits for it
    loop.state(0, Q0, QD, clock_ns=0)
    for _ in range(5):
        clock.now += 0.9
        loop.state(0, Q0, QD, clock_ns=0)
        loop.watch()
    assert not loop.simulator_lost and not any(level == "error" for level, _ in out.logs)
    clock.now += 1.5
    loop.watch()
    assert loop.simulator_lost
    loop.state(0, Q0, QD, clock_ns=0)
    assert not loop.simulator_lost and out.logs[-1] == ("info", "states are back: commanding again")


def test_a_stale_clock_does_not_stop_the_states_that_follow_the_last_one():
    """After a stall the controller's /clock lags: the next states are still answered (a
    lockstep simulator publishes no /clock while it waits for that answer)."""
    loop, out, clock = make_loop(expected=False)
    loop.state(500 * MS, Q0, QD, clock_ns=500 * MS)
    assert loop.state(800 * MS, Q0, QD, clock_ns=500 * MS) is None  # 0.3 s past the clock
    assert loop.state(801 * MS, Q0, QD, clock_ns=500 * MS) is None
    assert len(out.commands) == 3


def test_driven_by_clock_it_sends_again_from_the_clock_not_from_the_first_states():
    """Driven by /clock it hears no states: a reader that matched again (a controller
    back from a stop) gets the setpoints from the last /clock on, not the whole run."""
    sch, out = schedule(coords=("joint1",), lookahead=4)
    sch.period(MS)
    for k in range(25):  # the period learnt from the states, then /clock drives it
        sch.state(k * MS, Q0)
    for c in range(30, 1000, 10):
        sch.clock(c * MS)
    assert sch.clock_driven and sch.prev_ns == 24 * MS
    before = len(out.setpoints)
    n = sch.republish()
    again = [s for s, _ in out.setpoints[before:]]
    assert again == list(range(990 * MS, sch.published_ns + 1, MS)) and n == len(again) < 30


def test_a_reader_that_matched_late_gets_the_setpoints_ahead_again():
    """republish: from the last state heard to the newest published, the same stamps and
    values (a volatile reader that matched after they went out gets them)."""
    sch, out = schedule(coords=("joint1",), lookahead=4)
    assert sch.republish() == 0  # nothing yet
    sch.period(MS)
    sch.state(0, Q0)
    sch.state(MS, Q0)
    first = list(out.setpoints)
    n = sch.republish()
    again = out.setpoints[len(first) :]
    assert n == len(again) and [s for s, _ in again] == list(range(MS, sch.published_ns + 1, MS))
    for stamp, ref in again:
        same = next(r for s, r in first if s == stamp)
        np.testing.assert_array_equal(ref.position, same.position)
        np.testing.assert_array_equal(ref.velocity, same.velocity)
