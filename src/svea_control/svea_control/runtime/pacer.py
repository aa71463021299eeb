"""Pacing of a cycle thread: absolute deadlines, sleep then a short bounded spin,
garbage collection kept out of the deadline window, stalls counted.

The spin never takes more than ``max_spin_fraction`` of the period, so a thread on
SCHED_FIFO sleeps for most of each period and the kernel's RT throttling (95 % of
each second by default) never stops it.  Each turn of the spin releases the GIL
(``time.sleep(0)``), so the executor thread can take in messages meanwhile.
"""

from __future__ import annotations

import gc
import math
import sys
import time
from typing import Sequence

import numpy as np

from ..rt import RealtimeError, apply_realtime, set_timer_slack

STALL_S = 5e-3
"""A wake-up this late counts as a stall on /diagnostics."""

TIMER_SLACK_NS = 1000
"""The cycle thread's timer slack: its sleeps end within about the kernel's wake-up latency
of the deadline, so a short spin covers the rest (the default slack, 50 us, overshoots a
sleep by more than the spin)."""

SWITCH_INTERVAL_S = 1e-4
"""GIL switch interval while a cycle runs: Python's 5 ms default would let the
executor thread hold the cycle thread for 15 periods at 3 kHz."""


class WakeErrors:
    """Ring buffer of the last ``size`` wake-up errors [s]; percentiles on demand."""

    def __init__(self, size: int = 1 << 16) -> None:
        self.buf = np.zeros(size)
        self.i = 0

    def add(self, err: float) -> None:
        self.buf[self.i % self.buf.size] = err
        self.i += 1

    def percentiles_us(self) -> dict[str, float]:
        n = min(self.i, self.buf.size)
        if n == 0:
            nan = float("nan")
            return {"p50_us": nan, "p99_us": nan, "p999_us": nan, "max_us": nan}
        a = self.buf[:n] * 1e6
        p50, p99, p999 = np.percentile(a, [50.0, 99.0, 99.9])
        return {"p50_us": float(p50), "p99_us": float(p99), "p999_us": float(p999), "max_us": float(a.max())}


class Pacer:
    """Wakes a loop at ``rate_hz`` on absolute deadlines t0 + k T.

    :param spin_us: busy-wait this long before each deadline (capped at
        ``max_spin_fraction`` of the period); the rest of the wait sleeps, with the
        thread's timer slack at :data:`TIMER_SLACK_NS`.
    :param manage_gc: freeze the objects of start-up and run the collector only
        from :meth:`slack` (generation 0 every ``gc_every`` cycles, 1 every 64th
        time, 2 every 4096th), never inside
        the deadline window.

    The ticks are numbered on the grid t0 + i T of :meth:`anchor` (:attr:`tick`, the
    tick of the last wake).  A wake-up more than one period late counts as *late*; the
    missed ticks are skipped, not caught up, and the deadlines are re-anchored at now,
    so that the cycle after a late wake still has a whole period (the answer to a state
    sent by topic has time to come); that wake takes the grid tick nearest to it and
    :attr:`missed` says how many ticks it skipped.  The host advances its cycle counter
    by them, so that cycle k keeps the stamp of tick k
    (:class:`~svea_control.runtime.CycleClock`) within half a period.  More than
    :data:`STALL_S` late counts as a *stall*.
    """

    def __init__(self, rate_hz: float, spin_us: float = 10.0, max_spin_fraction: float = 0.25,
                 manage_gc: bool = True, gc_every: int = 64) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"rate_hz must be a finite number > 0, got {rate_hz!r}")
        self.rate_hz = float(rate_hz)
        self.T = 1.0 / self.rate_hz
        self.spin = min(max(0.0, spin_us * 1e-6), max_spin_fraction * self.T)
        self.manage_gc = manage_gc
        self.gc_every = max(1, int(gc_every))
        self.wake = WakeErrors()
        self.counts = {"cycles": 0, "late": 0, "stalls_over_5ms": 0, "gc_runs": 0, "missed_ticks": 0}
        self.t_next = 0.0        # the deadline of the last wake (the current tick's time)
        self.t_grid = 0.0        # the time of tick 0
        #: the grid tick of the last wake, and the ticks it skipped (0 unless it woke late)
        self.tick = 0
        self.missed = 0
        self._gc_was_enabled = gc.isenabled()
        self._started = False
        self.timer_slack_ns = -1   # set by start(): the cycle thread's timer slack [ns], -1 if unknown

    def start(self, rt_priority: int = 0, cpus: Sequence[int] = ()) -> str:
        """Call from the cycle thread before its first :meth:`wait`: scheduling, GIL
        switch interval, GC policy; returns what scheduling was applied.  Raises
        :class:`~svea_control.rt.RealtimeError` when the scheduling is refused."""
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL_S))
        self.timer_slack_ns = set_timer_slack(TIMER_SLACK_NS)
        applied = "default scheduling"
        if rt_priority > 0 or cpus:
            applied = apply_realtime(rt_priority, cpus)
        if self.manage_gc:
            self._gc_was_enabled = gc.isenabled()
            gc.collect()
            gc.freeze()          # start-up objects are never scanned again
            gc.disable()         # collections happen in slack(), outside the deadline window
        self.anchor(time.monotonic())
        self._started = True
        return applied

    def anchor(self, t0: float, next_tick: int = 1) -> None:
        """Tick i at ``t0 + i T``; the next :meth:`wait` waits for tick ``next_tick`` (0: at
        once, the first cycle runs at t0; 1: the first cycle ran at t0, before the wait)."""
        self.t_grid = t0
        self.tick = next_tick - 1
        self.t_next = t0 + self.tick * self.T

    def stop(self) -> None:
        """Give the process its automatic collector back."""
        if self.manage_gc and self._started and self._gc_was_enabled:
            gc.enable()
        self._started = False

    def wait(self) -> float:
        """Sleep until the next deadline; returns how late it woke [s]."""
        self.t_next += self.T
        deadline = self.t_next
        rem = deadline - time.monotonic()
        if rem > self.spin:
            time.sleep(rem - self.spin)
        now = time.monotonic()
        while now < deadline:
            time.sleep(0)       # releases the GIL on every turn
            now = time.monotonic()
        err = now - deadline
        c = self.counts
        c["cycles"] += 1
        self.wake.add(err)
        if err > self.T:
            c["late"] += 1
            if err > STALL_S:
                c["stalls_over_5ms"] += 1
            self.t_next = now   # skip the missed ticks; the next deadline a period from now
        tick = max(self.tick + 1, int(round((self.t_next - self.t_grid) * self.rate_hz)))
        self.missed = tick - self.tick - 1
        self.tick = tick
        c["missed_ticks"] += self.missed
        return err

    def slack(self) -> None:
        """Call after the cycle's work: collects garbage when there is time before the
        next deadline (at least half a period)."""
        if not self.manage_gc or self.counts["cycles"] % self.gc_every:
            return
        if self.t_next + self.T - time.monotonic() > 0.5 * self.T:
            k = self.counts["cycles"] // self.gc_every
            gc.collect(2 if k % 4096 == 0 else 1 if k % 64 == 0 else 0)
            self.counts["gc_runs"] += 1

    def stats(self) -> dict[str, float]:
        """Counters and wake-up error percentiles (``jitter_*_us``), late fraction."""
        c = dict(self.counts)
        c.update({f"jitter_{k}": v for k, v in self.wake.percentiles_us().items()})
        c["late_fraction"] = c["late"] / c["cycles"] if c["cycles"] else 0.0
        return c


__all__ = ["Pacer", "RealtimeError", "STALL_S", "WakeErrors"]
