"""The composed loop as a pure core (no ROS): the controller's loop inside the simulator's
stepping, lockstep equal to the offline loop, real time answering every state in its own
tick; the publishing hand-off; real time starting with the first command; the
trajectory told the period ahead of the states."""

from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np
import pytest

from arm_control.composed import ComposedLoop
from arm_control.offline import NODES, run_scenario
from arm_msgs_py.handoff import Handoff
from arm_sim.scenario import check_scenario, load_scenario
from arm_sim.stepping import PROTOCOL_PARAMS, SteppingCore

from rosgraph import FIXTURES

MS = 1_000_000


class Harness:
    """The three cores of a scenario with the controller composed into the simulator, and
    an in-memory trajectory whose setpoints are delivered between the loop's turns (as
    the executor thread delivers them: never inside a tick)."""

    def __init__(self, scenario, lockstep=True, duration=None):
        scen = load_scenario(scenario)
        built = check_scenario(scen, required=NODES)
        sim, ctl, traj = (built[n] for n in NODES)
        self.physics = ph = sim.physics
        T = scen.duration() if duration is None else duration
        self.steps = int(round(T / ph.dt))
        ph.reset(sim.q0, sim.qd0)
        self.now = 0.0
        protocol = {k: sim.params[k] for k in PROTOCOL_PARAMS}
        protocol.update(start_delay=0.0, stop_time=self.steps * ph.dt, hold_at=())
        self.core = SteppingCore(ph, self, lockstep=lockstep, clock=self.clock, **protocol)
        self.loop = ctl.loop(self, expected=lambda: True, clock=self.clock)
        self.schedule = traj.schedule(self)
        self.composed = ComposedLoop(self.core, self.loop)
        self.q, self.tau = {}, {}
        self.to_schedule: deque = deque()
        self.setpoints: deque = deque()
        self.stepping_on = False
        self.logs = []

    def clock(self):
        return self.now

    # the simulator's outputs
    def state(self, stamp_ns, ticks):
        self.composed.state(stamp_ns, self.physics.q, self.physics.qd)
        ph = self.physics
        self.q[stamp_ns] = q = ph.q.copy()
        self.to_schedule.append((stamp_ns, q, ticks))

    def stepping(self, on):
        self.stepping_on = on

    def log(self, level, message, every_tick=False):
        self.logs.append((level, message))

    # the controller's output
    def command(self, stamp_ns, out, tick):
        self.tau[stamp_ns] = out.tau
        self.composed.command(stamp_ns, out.tau)

    # the trajectory's output
    def setpoint(self, stamp_ns, ref):
        self.setpoints.append((stamp_ns, ref))

    def deliver(self):
        """What is in flight: the states to the trajectory, its setpoints to the loop."""
        moved = False
        sch = self.schedule
        while self.to_schedule:  # as the offline bus delivers them
            stamp, q, ticks = self.to_schedule.popleft()
            for fn, *args in sch.inputs_of_state(stamp, q, self.core.clock_due(ticks)):
                fn(*args)
            moved = True
        while self.setpoints:
            self.composed.setpoint(*self.setpoints.popleft())
            moved = True
        return moved


def test_composed_lockstep_equals_the_offline_loop():
    path = FIXTURES / "q5_obstacle_avoidance.yaml"
    h = Harness(path, duration=1.0)
    h.composed.watch(True)
    for _ in range(100_000):
        if h.core.stopped:
            break
        if not h.deliver():
            h.now += 1e-3  # nothing in flight: the watches
            h.composed.loop_watch()
    assert h.core.stopped and h.core.stats.ticks == h.steps == 1000
    offline = run_scenario(path, duration=1.0)
    q = np.array([h.q[k * MS] for k in range(h.steps + 1)])
    np.testing.assert_array_equal(q, offline.q)  # the same computations: bit for bit
    assert h.core.stats.answered == h.core.stats.published  # every state, by its own
    assert h.composed.refused == 0 and h.loop.counts["setpoint_waits_timed_out"] == 0


def test_composed_real_time_answers_every_state_in_its_own_tick():
    """Real time: each tick steps with the command of the state before and answers the new
    state before it ends; the arm steps with exactly the torques the loop gave."""
    path = FIXTURES / "q4_task_hierarchy.yaml"
    h = Harness(path, lockstep=False, duration=0.5)
    h.composed.watch(True)
    assert not h.stepping_on  # the arm holds until the first command
    for _ in range(50):
        if h.stepping_on:
            break
        h.deliver()
    assert h.stepping_on and h.core.stats.ticks == 0  # the first command started real time
    h.schedule.period(MS)  # the trajectory knows the period: setpoints ahead
    h.deliver()
    while not h.core.stopped:
        h.now += 1e-3
        # the command held for this period is the answer to this period's state
        assert h.core.latest_tau is h.tau[h.core.stamp_ns]
        h.composed.tick()
        h.deliver()
    s = h.core.stats
    assert s.ticks == 500 and s.answered == s.published  # every state in its own tick
    assert max(s.latencies) == 0.0  # the fake clock does not move within a tick


def test_a_setpoint_late_for_a_real_time_tick_holds_the_command_and_never_waits():
    path = FIXTURES / "q4_task_hierarchy.yaml"
    h = Harness(path, lockstep=False, duration=0.2)
    h.composed.watch(True)
    while not h.stepping_on:
        h.deliver()
    h.schedule.period(MS)
    h.deliver()
    h.setpoints.clear()
    for _ in range(40):  # the trajectory silent for 40 ticks: the loop steps on
        h.now += 1e-3
        h.composed.tick()
        h.to_schedule.clear()
    assert h.core.stats.ticks == 40 and not h.core.fault


def test_the_loop_lock_keeps_a_changing_thread_out_of_a_tick():
    """A change taken under :meth:`ComposedLoop.locked` never meets a tick halfway."""
    path = FIXTURES / "q4_task_hierarchy.yaml"
    h = Harness(path, lockstep=False, duration=100.0)
    h.composed.watch(True)
    while not h.stepping_on:
        h.deliver()
    inside = []
    stop = threading.Event()
    orig = h.loop.state

    def state(*a, **k):
        inside.append(1)
        try:
            return orig(*a, **k)
        finally:
            inside.pop()

    h.loop.state = state
    seen_inside = []

    def changer():
        while not stop.is_set():
            with h.composed.locked():
                seen_inside.append(len(inside))

    th = threading.Thread(target=changer)
    th.start()
    try:
        for _ in range(300):
            h.now += 1e-3
            h.composed.tick()
    finally:
        stop.set()
        th.join(10)
    assert seen_inside and max(seen_inside) == 0


# ------------------------------------------------------------------ the hand-off
def test_handoff_runs_batches_in_order_on_its_thread():
    out, threads = [], set()
    h = Handoff(capacity=1000)
    try:
        for k in range(100):
            h.defer(lambda k=k: (out.append(k), threads.add(threading.current_thread().name)))
            h.send()
        assert h.flush(5.0)
        assert out == list(range(100)) and threads == {"publisher"}
        assert h.sent == 100 and h.run == 100 and h.dropped == 0
    finally:
        h.close()


def test_handoff_flush_waits_for_the_batch_that_is_still_running():
    """flush() is exact: it does not report idle while a batch runs (the queue is empty
    then, but the batch's calls are not all done)."""
    started, gate, out = threading.Event(), threading.Event(), []
    h = Handoff()
    try:
        h.defer(lambda: (started.set(), gate.wait(30.0), out.append(1)))
        h.send()
        assert started.wait(30.0) and h.backlog == 0  # taken: the queue is empty
        assert not h.flush(0.05)  # still running
        gate.set()
        assert h.flush(30.0) and out == [1]
    finally:
        gate.set()
        h.close()


def test_handoff_never_waits_for_a_stuck_thread_it_drops_and_counts():
    gate = threading.Event()
    h = Handoff(capacity=3)
    try:
        h.defer(gate.wait)  # the publishing thread is stuck in this call
        h.send()
        while h.backlog:  # the publishing thread has taken the stuck batch
            time.sleep(0.001)
        sent = []

        def sends():
            for _ in range(10):
                h.defer(lambda: None)
                h.defer(lambda: None)
                sent.append(h.send())

        # the gate opens only after this: a send that waited for the stuck thread would
        # never return (the bound is a hang's, not a speed figure)
        sender = threading.Thread(target=sends)
        sender.start()
        sender.join(60.0)
        assert not sender.is_alive(), "send() waited for the stuck publishing thread"
        assert sent[:3] == [True] * 3 and not any(sent[3:])
        assert h.dropped == 7 and h.dropped_calls == 14
    finally:
        gate.set()
        h.close()


def test_handoff_counts_a_failing_call_and_goes_on():
    out = []
    h = Handoff()
    try:
        h.defer(lambda: 1 / 0)
        h.defer(out.append, 1)
        h.send()
        assert h.flush(5.0)
        assert out == [1] and h.errors == 1 and "ZeroDivisionError" in h.last_error
    finally:
        h.close()


def test_handoff_rejects_a_capacity_below_one():
    with pytest.raises(ValueError, match="capacity"):
        Handoff(capacity=0)
