"""The states a recording misses, counted from the gaps in /joint_states's stamps."""

from __future__ import annotations

from arm_sim.stamp_gaps import StampGaps

MS = 1_000_000


def gaps_of(stamps):
    g = StampGaps()
    for t in stamps:
        g.add(t)
    return g


def test_a_complete_run_misses_nothing():
    g = gaps_of(range(0, 1000 * MS, MS))
    assert (g.expected, g.count, g.missing) == (1000, 1000, 0)


def test_the_states_of_the_gaps_are_counted():
    stamps = [t for t in range(0, 1000 * MS, MS) if not 100 * MS <= t < 350 * MS]
    g = gaps_of(stamps)
    assert g.expected == 1000 and g.missing == 250


def test_a_gap_before_the_first_single_step_is_counted_too():
    # the period is the smallest step, learned once two consecutive states came
    g = gaps_of([0, 5 * MS, 6 * MS, 7 * MS])
    assert g.step == MS and g.expected == 8 and g.missing == 4


def test_a_repeated_stamp_is_one_state_and_a_late_one_fills_its_gap():
    g = gaps_of([0, MS, MS, 3 * MS, 2 * MS, 4 * MS])
    assert g.count == 4 and g.behind == 1 and g.missing == 0


def test_nothing_or_one_state_misses_nothing():
    assert gaps_of([]).missing == 0
    one = gaps_of([7 * MS])
    assert one.expected == 1 and one.missing == 0
