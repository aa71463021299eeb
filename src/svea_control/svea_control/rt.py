"""Real-time scheduling for a cycle thread: SCHED_FIFO priority, CPU affinity and the
timer slack of its sleeps.

Linux applies both per thread when called with pid 0 from that thread. Used by the
plant's (and the hardware node's) cycle thread; everything else in the process
keeps the default policy.
"""

from __future__ import annotations

import os
from typing import Sequence


class RealtimeError(OSError):
    """The requested scheduling could not be applied (names what and why)."""


def apply_realtime(priority: int = 0, cpus: Sequence[int] = ()) -> str:
    """Put the calling thread on SCHED_FIFO ``priority`` (0: leave the policy) and
    pin it to ``cpus`` (empty: leave the affinity).  Returns what was applied;
    raises :class:`RealtimeError` naming the setting that failed."""
    done = []
    if cpus:
        want = {int(c) for c in cpus}
        have = os.sched_getaffinity(0)
        if not want <= set(range(os.cpu_count() or 1)):
            raise RealtimeError(f"cpu_affinity {sorted(want)}: this machine has CPUs 0..{(os.cpu_count() or 1) - 1}")
        try:
            os.sched_setaffinity(0, want)
        except OSError as exc:
            raise RealtimeError(f"cpu_affinity {sorted(want)} (was {sorted(have)}): {exc.strerror}") from exc
        done.append(f"pinned to CPU {','.join(map(str, sorted(want)))}")
    if priority > 0:
        lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
        if not lo <= priority <= hi:
            raise RealtimeError(f"rt_priority {priority}: SCHED_FIFO allows {lo}..{hi}")
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            raise RealtimeError(f"rt_priority {priority}: SCHED_FIFO refused ({exc.strerror}; needs root or "
                                "CAP_SYS_NICE / an rtprio limit)") from exc
        done.append(f"SCHED_FIFO {priority}")
    return ", ".join(done) or "default scheduling"


PR_SET_TIMERSLACK = 29
PR_GET_TIMERSLACK = 30


def set_timer_slack(ns: int) -> int:
    """Let the calling thread's sleeps end at most ``ns`` after their deadline (Linux
    ``prctl(PR_SET_TIMERSLACK)``, per thread; the default 50 us makes a sleep overshoot by
    about that much); returns the slack in force, or -1 where it cannot be set."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(max(1, int(ns))), 0, 0, 0) != 0:
            return -1
        return int(libc.prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0))
    except (OSError, AttributeError):
        return -1


def current_policy() -> tuple[int, int, frozenset[int]]:
    """(policy, priority, affinity) of the calling thread."""
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, frozenset(os.sched_getaffinity(0))
