"""Real-time scheduling for a cycle thread: SCHED_FIFO priority and CPU affinity.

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


def current_policy() -> tuple[int, int, frozenset[int]]:
    """(policy, priority, affinity) of the calling thread."""
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, frozenset(os.sched_getaffinity(0))
