"""The cycle pacer: bounded spin, GC policy, lateness accounting.  Only what holds on
a loaded machine is asserted (a sleep long enough that it must count)."""

import gc
import time

import pytest

from svea_control.runtime import STALL_S, Pacer


def test_spin_is_bounded_to_a_fraction_of_the_period():
    assert Pacer(3000.0, spin_us=1000.0).spin == pytest.approx(0.25 / 3000.0)
    assert Pacer(100.0, spin_us=100.0).spin == pytest.approx(100e-6)


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_rate_is_refused(rate):
    with pytest.raises(ValueError, match="rate_hz"):
        Pacer(rate)


def test_a_stall_is_counted_and_the_deadlines_reanchored():
    p = Pacer(1000.0)
    p.start()
    try:
        for _ in range(5):
            p.wait()
        tick0, grid = p.tick, p.t_grid
        t0 = time.monotonic()
        time.sleep(0.03)          # 30 periods lost
        err = p.wait()
        assert err > STALL_S
        c = p.stats()
        assert c["late"] >= 1 and c["stalls_over_5ms"] >= 1 and c["cycles"] == 6
        # missed ticks are skipped: the next deadline is one period after now, not 30 in the past
        assert p.t_next >= t0 + 0.03
        # ... and counted: this wake took the grid tick nearest to it
        assert p.missed >= 29 and c["missed_ticks"] >= p.missed
        assert p.tick == tick0 + 1 + p.missed == round((p.t_next - grid) / p.T)
        assert c["jitter_max_us"] > STALL_S * 1e6
    finally:
        p.stop()


def test_gc_runs_only_from_slack_while_the_cycle_runs():
    was = gc.isenabled()
    p = Pacer(1000.0, gc_every=1)
    p.start()
    try:
        assert not gc.isenabled()
        p.wait()
        p.slack()
        assert p.counts["gc_runs"] <= 1
    finally:
        p.stop()
        gc.unfreeze()
    assert gc.isenabled() == was


def test_the_spin_keeps_the_thread_asleep_most_of_the_period():
    # 3 kHz for 0.5 s with no work: the thread's CPU time is the spin's (capped at a quarter
    # of the period) plus the wake-ups; a load elsewhere only lengthens the sleeps
    p = Pacer(3000.0, spin_us=1000.0)
    p.start()
    try:
        c0, t0 = time.thread_time(), time.monotonic()
        while time.monotonic() - t0 < 0.5:
            p.wait()
        busy = (time.thread_time() - c0) / (time.monotonic() - t0)
    finally:
        p.stop()
        gc.unfreeze()
    assert busy < 0.6, f"the pacing thread was busy {100 * busy:.0f} % of the time"


def test_ticks_follow_the_grid_of_the_anchor():
    p = Pacer(1000.0)
    p.start()
    try:
        p.anchor(time.monotonic(), next_tick=0)
        p.wait()
        assert p.tick == 0 and p.missed == 0         # tick 0: at once
        for _ in range(5):
            p.wait()
        # on time or late, the tick of each wake is the grid tick nearest to it
        assert p.tick == 5 + p.counts["missed_ticks"] == round((p.t_next - p.t_grid) / p.T)
    finally:
        p.stop()


def test_the_cycle_threads_sleeps_get_a_1_us_timer_slack_and_other_threads_keep_theirs():
    # Linux keeps the slack per thread: the pacer sets its cycle thread's, nobody else's
    import ctypes
    import threading

    from svea_control.rt import PR_GET_TIMERSLACK, set_timer_slack

    libc = ctypes.CDLL(None)
    got = {}
    started = threading.Event()
    done = threading.Event()

    def cycle():
        got["before"] = set_timer_slack(50_000)
        p = Pacer(1000.0, manage_gc=False)
        p.start()
        got["pacer"] = p.timer_slack_ns
        got["cycle"] = libc.prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
        started.set()

    def other():
        set_timer_slack(50_000)
        started.wait(5.0)
        got["other"] = libc.prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
        done.set()

    threads = [threading.Thread(target=other), threading.Thread(target=cycle)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(5.0)
    assert done.is_set()
    assert got == {"before": 50_000, "pacer": 1000, "cycle": 1000, "other": 50_000}
