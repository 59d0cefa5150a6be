"""Timed parameter changes land on the first tick at or after their time: the lockstep
simulator holds that state (hold_at) until the change is made, and the offline loop
makes it there too; the real-time core repeats its initial state until a command."""

from __future__ import annotations

import numpy as np
import pytest
from test_protocol import TAU, make_core, started

from arm_control.offline import run_scenario

from rosgraph import FIXTURES

Q5 = FIXTURES / "q5_obstacle_avoidance.yaml"


def _change(tmp_path, t: float):
    extra = tmp_path / "change.yaml"
    extra.write_text(
        "bringup:\n  ros__parameters:\n"
        f'    set_parameters: ["{t!r} controller task_stack [operational]"]\n'
    )
    return extra


def test_the_core_holds_the_state_of_the_first_tick_at_or_after_hold_at():
    core, out, clock = started(hold_at=[0.0025])
    for _ in range(2):
        core.command(core.stamp_ns, TAU)
    assert out.states[-1] == (2_000_000, 2) and not core.holding
    core.command(core.stamp_ns, TAU)  # steps to 3 ms: the first tick at or after 2.5 ms
    assert core.holding and out.states[-1] == (2_000_000, 2)  # held back: not published
    assert core.status() == "holding"
    assert any("holding at t = 0.003000 s" in m for _, m in out.logs)
    clock.now += 10.0  # nothing is due while it holds: no fault, however long
    core.watch(ready=True)
    core.realtime_tick()
    assert not core.fault and core.stats.ticks == 3
    core.set(hold_at=[0.0025, 0.1])  # still at or before now: still held
    assert core.holding
    core.set(hold_at=[0.1])  # taken out: the state goes out, the command is due from now
    assert not core.holding and out.states[-1] == (3_000_000, 3)
    clock.now += 0.5
    core.watch(ready=True)
    assert not core.fault


def test_the_real_time_core_repeats_its_initial_state_until_the_first_command():
    core, out, clock = make_core(lockstep=False, state_repeat=0.1, command_timeout=5.0)
    core.watch(ready=True)
    assert out.states == [(0, 0)]
    clock.now += 0.05
    core.watch(ready=True)
    assert len(out.states) == 1
    clock.now += 0.06
    core.watch(ready=True)
    assert out.states == [(0, 0), (0, 0)] and core.stats.published == 1  # not counted twice
    core.command(0, TAU)
    clock.now += 0.5
    core.watch(ready=True)
    assert len(out.states) == 2  # a command came: no repetition


def test_lockstep_never_repeats_its_initial_state():
    core, out, clock = make_core(state_repeat=0.1, command_timeout=5.0)
    core.watch(ready=True)
    for _ in range(5):
        clock.now += 0.11
        core.watch(ready=True)
    assert out.states == [(0, 0)]


@pytest.mark.parametrize(("t", "tick"), [(0.5, 500), (0.5004, 501), (0.5006, 501)])
def test_offline_a_change_lands_before_the_first_tick_at_or_after_its_time(tmp_path, t, tick):
    """The state of tick k (the first with t_k >= t) is answered by the new stack: the states up
    to it are the unchanged run's, the next one is not."""
    changed = run_scenario(Q5, duration=1.0, params=[_change(tmp_path, t)])
    plain = run_scenario(Q5, duration=1.0)
    assert np.array_equal(changed.q[: tick + 1], plain.q[: tick + 1])
    assert not np.array_equal(changed.q[tick + 1], plain.q[tick + 1])


def test_offline_takes_overlays_as_bringup_does(tmp_path):
    extra = tmp_path / "short.yaml"
    extra.write_text("trajectory:\n  ros__parameters:\n    times: [0.0, 2.0]\n")
    fast = run_scenario(Q5, duration=1.0, params=[extra])
    plain = run_scenario(Q5, duration=1.0)
    assert np.abs(fast.q - plain.q).max() > 1e-3
