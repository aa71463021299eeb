"""The command rule of a node that owns the cycle (the plant, the hardware node):
which motor torque command applies this cycle, when the watchdog trips, and the
timing account (on time, late, missing, latency).  No rclpy here: the owner calls
:meth:`published` when it publishes a state and :meth:`admit` for each command.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

import numpy as np

from ..timing import LatencyWindow
from .clock import CycleClock
from .command import CommandRefused, TorqueCommand


class CommandGate:
    """Commands answer states by stamp; the newest command not older than
    ``max_age`` cycles is applied; none acceptable for ``watchdog_cycles`` cycles
    trips safe torque off (latched until :meth:`clear_sto`).

    Both count the cycles the owner ran (with or without a state from its joint): a
    command's age is the number of cycles run since the state it answers, and the
    watchdog's count, like the age, leaves out ticks the owner skipped while it woke late
    (:meth:`skip`), so a stalled owner is not taken for a silent controller and the rule is
    the same whether or not the machine keeps up.

    The watchdog's bound also holds in the owner's time: a command is never applied more
    than ``watchdog_cycles`` ticks after the state it answers, however few cycles ran in
    between.  An owner that stalled longer than that (a whole process frozen in a DDS
    call while a peer dies, for instance) resumes with zero torque until a fresh command
    comes, not with the torque of a controller that may be gone."""

    def __init__(self, n: int, tau_m_max: np.ndarray, rate_hz: float, max_age: int, watchdog_cycles: int,
                 clock: CycleClock | None = None) -> None:
        self.n, self.tau_m_max, self.rate_hz = n, np.asarray(tau_m_max, float), rate_hz
        self.clock = clock if clock is not None else CycleClock(rate_hz)   # the owner's cycle stamps
        self.max_age, self.watchdog_cycles = max_age, watchdog_cycles
        self.lock = threading.Lock()
        self.cmd: TorqueCommand | None = None
        self.pub_time: dict[int, float] = {}
        self.answered: set[int] = set()
        self.latency = LatencyWindow(20000)
        self.counts = {"cycles": 0, "answers": 0, "on_time": 0, "not_on_time": 0, "stale": 0, "rejected": 0,
                       "watchdog_trips": 0, "overruns": 0}
        self.standby = True
        self.sto = False
        self.trip_reason = ""
        #: called with the reason when safe torque off latches (the owner logs it, faults its joint)
        self.on_trip: Callable[[str], None] = lambda reason: None
        self._k = 0
        self._counter: Callable[[], int] | None = None
        self.k_first = 0
        self.last_good_k = 0
        self.skipped = 0          # ticks the owner skipped (woke late): no state was published for them
        self.skipped_total = 0    # ... all of them, standby included: tick k is cycle k - skipped_total run
        self.pub_run: dict[int, int] = {}   # recent published states: stamp -> the cycle run it was

    @property
    def k(self) -> int:
        """The owner's cycle counter: its joint's, once :meth:`bind` gave it one."""
        return self._k if self._counter is None else self._counter()

    @k.setter
    def k(self, value: int) -> None:
        if self._counter is not None:
            raise AttributeError("k follows the joint this gate is bound to")
        self._k = int(value)

    def bind(self, counter: Callable[[], int] | None) -> None:
        """Count cycles with ``counter`` (the joint's ``k``): the host's one cycle counter."""
        self._counter = counter

    def stamp(self, k: int | None = None) -> int:
        return self.clock.stamp(self.k if k is None else k)

    def skip(self, m: int) -> None:
        """``m`` ticks passed without a cycle (the owner woke late): ``k`` moves on with the
        clock (the stamps stay on it); the watchdog, which watches the source of the
        commands, and the command ages do not count them (the owner stalled, not the
        controller), and the timing account expects no states for them."""
        if self._counter is None:   # a bound counter moved on with its joint
            self._k += m
        self.last_good_k += m
        self.skipped_total += m
        if not self.standby:
            self.skipped += m

    def published(self, stamp_ns: int) -> None:
        with self.lock:
            self.pub_time[stamp_ns] = time.monotonic()
            self.pub_run.setdefault(stamp_ns, self.clock.cycle(stamp_ns) - self.skipped_total)
            if len(self.pub_time) > 4 * (self.max_age + 2) + 64:
                for old in sorted(self.pub_time)[: len(self.pub_time) // 2]:
                    self.pub_time.pop(old, None)
                    self.pub_run.pop(old, None)
                    self.answered.discard(old)

    def age(self, cmd: TorqueCommand, latest_k: int) -> int:
        """The cycles run from the state ``cmd`` answers to tick ``latest_k`` (a large number
        when that state is not among the recent ones)."""
        i = self.pub_run.get(cmd.stamp_ns)
        return (latest_k - self.skipped_total) - i if i is not None else 1 << 30

    def check(self, cmd: TorqueCommand) -> None:
        """Raise :class:`CommandRefused` for a command that must be refused."""
        if np.any(np.abs(cmd.tau_m) > self.tau_m_max):
            raise CommandRefused(f"effort: |tau_m| above tau_m_max {self.tau_m_max.tolist()}: {cmd.tau_m.tolist()}")
        if cmd.stamp_ns > self.stamp():
            raise CommandRefused(f"header.stamp {cmd.stamp_ns} ns answers a state not published yet "
                               f"(time {self.stamp()} ns)")

    def admit(self, cmd: TorqueCommand, now: float) -> None:
        """Account for a valid command and keep it if it is the newest."""
        with self.lock:
            t_pub = self.pub_time.get(cmd.stamp_ns)
            if t_pub is not None and cmd.stamp_ns not in self.answered:
                self.answered.add(cmd.stamp_ns)
                self.counts["answers"] += 1
                self.latency.add(now - t_pub)
            if self.cmd is None or cmd.stamp_ns > self.cmd.stamp_ns:
                self.cmd = cmd
            if self.standby:
                self.standby = False
                self.k_first = self.k

    def answered_in_process(self, cmd: TorqueCommand, latency_s: float) -> None:
        """A command computed in this process for the state it answers (composed): kept as
        the newest, and timed by the chain (state in to command ready), not by arrival."""
        with self.lock:
            self.answered.add(cmd.stamp_ns)
            self.counts["answers"] += 1
            self.latency.add(latency_s)
        self.admit(cmd, time.monotonic())

    def select(self, latest_k: int, woke_late: bool | None = None, count: bool = True) -> np.ndarray | None:
        """The command to apply now, when the newest published state is cycle ``latest_k``:
        zeros in standby, None when the newest command is stale (answers a state more than
        ``max_age`` cycles run, or more than ``watchdog_cycles`` ticks, before ``latest_k``).
        Counted on time when it answers ``latest_k`` itself (``woke_late`` given: when the
        owner's cycle woke on its tick, for commands computed in its own cycle).
        ``count=False``: the choice only, nothing counted."""
        latest = self.stamp(latest_k) if latest_k >= 0 else None
        with self.lock:
            cmd = self.cmd
            answered_latest = latest is not None and latest in self.answered
            age = 0 if cmd is None else self.age(cmd, latest_k)
            ticks = 0 if cmd is None else latest_k - self.clock.cycle(cmd.stamp_ns)
        if cmd is None or self.standby:
            return np.zeros(self.n)
        if latest is not None and count:
            on_time = answered_latest and cmd.stamp_ns == latest if woke_late is None else not woke_late
            self.counts["on_time" if on_time else "not_on_time"] += 1
        if age > self.max_age or ticks > self.watchdog_cycles:
            if count:
                self.counts["stale"] += 1
            return None
        if count:
            self.last_good_k = self.k
        return cmd.tau_m

    def applied_in_process(self, woke_late: bool) -> None:
        """A command computed in the owner's own cycle for the state just read is applied:
        on time unless that cycle woke late; it resets the watchdog."""
        self.counts["not_on_time" if woke_late else "on_time"] += 1
        self.last_good_k = self.k

    def watchdog(self, have_command: bool) -> bool:
        """The one command watchdog: True when it trips now (no acceptable command for
        ``watchdog_cycles`` cycles run, outside standby)."""
        if self.standby or self.sto:
            return False
        if not have_command and self.k - self.last_good_k >= self.watchdog_cycles:
            self.trip(f"no acceptable command for {self.watchdog_cycles} cycles")
            return True
        return False

    def trip(self, reason: str) -> None:
        """Latch safe torque off for ``reason`` (until :meth:`clear_sto`): the one place a
        watchdog trip is counted."""
        if self.sto:
            return
        self.sto, self.trip_reason = True, reason
        self.on_trip(reason)
        self.counts["watchdog_trips"] += 1   # last: whoever reads the count sees the trip's effects

    def clear_sto(self) -> None:
        self.sto = False
        self.trip_reason = ""
        self.last_good_k = self.k

    def timing_counts(self) -> dict[str, Any]:
        """Counters plus derived late / missing numbers (see the plant's docstring)."""
        c = dict(self.counts)
        published = (self.k - self.k_first + 1 - self.skipped) if not self.standby else 0
        missing = max(0, published - c["answers"] - 1)
        late = max(0, c["not_on_time"] - missing)
        decided = c["on_time"] + c["not_on_time"]
        # missing counts the cycles that ran without a command, those without a state (a CAN
        # joint's) included, which decide nothing: its share of every cycle that ran
        ran = max(decided, published - 1)
        c.update(missing=missing, late=late, late_fraction=late / decided if decided else 0.0,
                 missing_fraction=missing / ran if ran else 0.0,
                 newest_command_stamp_ns=self.cmd.stamp_ns if self.cmd is not None else -1)
        return c
