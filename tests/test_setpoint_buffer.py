"""The setpoint buffer the controller node and the offline runner share."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm_control.setpoint_buffer import SetpointBuffer
from arm_msgs_py.reference import Reference


def ref(x: float, v: float = 0.5, a: float = 0.1) -> Reference:
    return Reference(("x",), np.array([x]), np.array([v]), np.array([a]))


def test_a_state_is_answered_with_the_setpoint_of_its_own_time():
    buf = SetpointBuffer(timeout=0.5)
    for k in range(5):
        buf.add(k * 1000, ref(float(k)))
    found = buf.lookup(2000, waited=0.0)
    assert not found.wait and found.exact and not found.timed_out
    assert found.reference.position[0] == 2.0 and found.reference.velocity[0] == 0.5
    assert len(buf) == 3  # the older ones are forgotten, the later ones kept


def test_a_missing_setpoint_is_waited_for_then_the_last_one_is_held_at_rest():
    buf = SetpointBuffer(timeout=0.5)
    buf.add(1000, ref(1.0))
    assert buf.lookup(2000, waited=0.1).wait
    assert buf.lookup(2000, waited=0.49).wait
    found = buf.lookup(2000, waited=0.5)
    assert found.timed_out and not found.exact and not found.wait
    np.testing.assert_array_equal(found.reference.position, [1.0])
    np.testing.assert_array_equal(found.reference.velocity, [0.0])  # at rest
    np.testing.assert_array_equal(found.reference.acceleration, [0.0])
    # absent now: the next state does not wait again, and the give-up is not counted twice
    again = buf.lookup(3000, waited=0.0)
    assert not again.wait and not again.timed_out
    np.testing.assert_array_equal(again.reference.position, [1.0])
    # a setpoint that comes back ends the absence
    assert buf.add(4000, ref(4.0)) is True
    assert buf.lookup(5000, waited=0.0).wait


def test_no_wait_without_a_publisher_or_when_a_newer_state_is_waiting():
    buf = SetpointBuffer(timeout=10.0)
    assert buf.lookup(1000, waited=0.0, expected=False).reference is None  # tasks hold
    assert not buf.lookup(1000, waited=0.0, give_up=True).wait
    assert not buf.absent  # giving up for a newer state is not a timeout


def test_while_published_waits_as_long_as_a_publisher_is_there():
    """Lockstep's wait: no timeout while a publisher is there (overdue said once a
    wait); its publisher gone, given up at once (counted once); never a give-up counted
    where no publisher ever was."""
    buf = SetpointBuffer(timeout=0.5, wait="while_published")
    assert buf.lookup(0, waited=0.1).wait
    overdue = buf.lookup(0, waited=0.6)
    assert overdue.wait and overdue.overdue and not overdue.timed_out
    later = buf.lookup(0, waited=600.0)
    assert later.wait and not later.overdue  # said once
    buf.add(0, ref(0.0))
    assert buf.lookup(0, waited=600.0).exact
    assert buf.lookup(1000, waited=600.0).wait  # the next wait: no timeout either
    gone = buf.lookup(1000, waited=600.0, expected=False)
    assert gone.timed_out and not gone.wait and gone.reference.position[0] == 0.0
    again = buf.lookup(2000, waited=0.0, expected=False)
    assert not again.wait and not again.timed_out
    # a newer state still answers the waiting one at once
    assert not buf.lookup(3000, 9.0, give_up=True).wait
    never = SetpointBuffer(0.5, "while_published")
    found = never.lookup(0, waited=0.0, expected=False)
    assert not found.wait and not found.timed_out and found.reference is None


def test_an_unknown_wait_policy_is_refused():
    with pytest.raises(ValueError, match="setpoint_wait"):
        SetpointBuffer(0.5, "forever")


def test_a_setpoint_newer_than_the_state_is_never_used_for_it():
    buf = SetpointBuffer(timeout=0.0)
    buf.add(5000, ref(5.0))
    found = buf.lookup(1000, waited=math.inf)
    assert found.reference is None  # only setpoints at or before the state are held


@pytest.mark.parametrize("bad", [-1.0, math.nan])
def test_bad_timeout_is_rejected(bad):
    with pytest.raises(ValueError, match="setpoint_timeout"):
        SetpointBuffer(bad)
