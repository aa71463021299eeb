"""CommandGate, the command rule of the plant and hardware nodes, on hand-made
sequences: which command applies, on-time accounting, staleness, the watchdog."""

from __future__ import annotations

import numpy as np
import pytest

from svea_control.core.scenario import cycle_stamp_ns
from svea_control.runtime.command import CommandRefused, TorqueCommand
from svea_control.runtime.command_gate import CommandGate

RATE = 1000.0


def gate(max_age: int = 2, watchdog: int = 5) -> CommandGate:
    return CommandGate(1, np.array([100.0]), RATE, max_age, watchdog)


def cmd(k: int, tau: float) -> TorqueCommand:
    return TorqueCommand(cycle_stamp_ns(k, RATE), np.array([tau]))


def publish(g: CommandGate, k: int) -> None:
    g.k = k
    g.published(g.stamp(k))


def test_standby_until_the_first_command() -> None:
    g = gate()
    publish(g, 0)
    assert np.array_equal(g.select(0), [0.0]) and g.counts["on_time"] == g.counts["not_on_time"] == 0


def test_the_answer_to_the_newest_state_is_on_time() -> None:
    g = gate()
    publish(g, 0)
    g.admit(cmd(0, 3.0), 0.0)
    publish(g, 1)
    g.admit(cmd(1, 4.0), 0.0)
    assert g.select(1) == pytest.approx([4.0])
    assert (g.counts["on_time"], g.counts["not_on_time"]) == (1, 0)
    assert g.counts["answers"] == 2


def test_an_older_answer_applies_until_max_age_then_is_stale() -> None:
    g = gate(max_age=2)
    publish(g, 3)
    g.admit(cmd(3, 7.0), 0.0)
    for latest, expect in ((4, [7.0]), (5, [7.0]), (6, None)):
        publish(g, latest)
        out = g.select(latest)
        assert (out is None) if expect is None else (out == pytest.approx(expect))
    assert g.counts["not_on_time"] == 3 and g.counts["stale"] == 1


def test_watchdog_trips_once_after_its_cycles() -> None:
    g = gate(max_age=0, watchdog=5)
    publish(g, 0)
    g.admit(cmd(0, 1.0), 0.0)
    g.select(0)
    trips = []
    for k in range(1, 12):
        publish(g, k)
        trips.append(g.watchdog(g.select(k) is not None))
    assert trips.index(True) == 4 and trips.count(True) == 1 and g.sto
    g.clear_sto()
    assert not g.sto


def test_refused_commands_name_the_reason() -> None:
    g = gate()
    publish(g, 2)
    with pytest.raises(CommandRefused, match="above tau_m_max"):
        g.check(cmd(2, 150.0))
    with pytest.raises(CommandRefused, match="answers a state not published yet"):
        g.check(cmd(3, 1.0))
    g.check(cmd(2, 99.0))


def test_skipped_ticks_neither_age_the_command_nor_feed_the_watchdog() -> None:
    # command answering state 3; the owner skips ticks 4..7 and publishes states 8, 9, 10
    # (a stall shorter than the watchdog's cycles: see the next test for a longer one)
    g = gate(max_age=2, watchdog=8)
    publish(g, 3)
    g.admit(cmd(3, 7.0), 0.0)
    g.select(3)
    g.skip(4)
    assert g.k == 7 and g.skipped == 4
    assert not g.watchdog(False)          # a stall of the owner is not a silent controller
    got = []
    for k in (8, 9, 10):                  # ages count the states published: 1, 2, then stale
        publish(g, k)
        got.append(g.select(k))
    assert got[0] == pytest.approx([7.0]) and got[1] == pytest.approx([7.0]) and got[2] is None


def test_a_stall_longer_than_the_watchdog_leaves_no_command_to_apply() -> None:
    # command answering state 3; the owner stalls over ticks 4..12 (9 ticks, watchdog 5)
    # and publishes state 13: one cycle run since the command's state, but 10 ticks of
    # the owner's time, more than the watchdog allows a command to act
    g = gate(max_age=2, watchdog=5)
    publish(g, 3)
    g.admit(cmd(3, 7.0), 0.0)
    assert g.select(3) == pytest.approx([7.0])
    g.skip(9)
    publish(g, 13)
    assert g.select(13) is None and g.counts["stale"] == 1
    assert not g.watchdog(False) and not g.sto     # the latch still counts cycles run, not ticks
    g.admit(cmd(13, 5.0), 0.0)                     # a fresh answer applies at once
    assert g.select(13) == pytest.approx([5.0])
    # at the bound itself the command still applies: 5 ticks after its state
    g.skip(4)
    publish(g, 18)
    assert g.select(18) == pytest.approx([5.0])


def test_skipped_ticks_are_not_counted_as_missing_answers() -> None:
    g = gate(max_age=2, watchdog=100)
    for k in range(5):
        publish(g, k)
        g.admit(cmd(k, 1.0), 0.0)
        g.select(k)
    g.skip(10)                   # no state went out for ticks 5..14
    for k in range(15, 20):
        publish(g, k)
        g.admit(cmd(k, 1.0), 0.0)
        g.select(k)
    c = g.timing_counts()
    assert c["answers"] == 10 and c["missing"] == 0, c


def test_the_gate_counts_cycles_on_the_owners_clock() -> None:
    from svea_control.runtime import CycleClock
    clock = CycleClock(RATE, start_ns=1_766_000_000_000_000_123)
    g = CommandGate(1, np.array([100.0]), RATE, 2, 5, clock=clock)
    g.k = 10
    g.published(g.stamp(10))
    g.admit(TorqueCommand(clock.stamp(10), np.array([2.0])), 0.0)
    for k, expect in ((11, [2.0]), (12, [2.0]), (13, None)):
        g.k = k
        g.published(g.stamp(k))
        out = g.select(k)
        assert (out is None) if expect is None else out == pytest.approx(expect)
    with pytest.raises(CommandRefused, match="not published yet"):
        g.check(TorqueCommand(clock.stamp(14), np.array([1.0])))


def test_missing_fraction_is_a_share_of_the_cycles_that_ran() -> None:
    g = gate(max_age=2, watchdog=1000)
    for k in range(5):           # 5 states out and answered
        publish(g, k)
        g.admit(cmd(k, 1.0), 0.0)
        g.select(k)
    # cycles 5..18 ran without a state (a CAN joint that did not answer): nothing published,
    # nothing decided; cycle 19 has a state again
    publish(g, 19)
    g.select(19)
    c = g.timing_counts()
    assert c["answers"] == 5 and c["missing"] == 14, c
    assert c["missing_fraction"] == pytest.approx(14 / 19)   # not 14 / 6 decided: at most 1
