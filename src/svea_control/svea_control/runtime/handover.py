"""A value handed from the executor thread to the cycle thread at a cycle boundary.

The executor thread (parameter callbacks, services) :meth:`Handover.offer` s a
value; the cycle thread :meth:`Handover.take` s it at the start of its next cycle.
Both run under one lock, so a value offered while the cycle takes the previous
one is kept for the next cycle instead of being overwritten by a clear (no change
is lost).  The newest offer wins: each offer is a complete set (the node builds it
from all its current parameters), so it includes every change accepted before it.
"""

from __future__ import annotations

import threading
from typing import Generic, TypeVar

T = TypeVar("T")


class Handover(Generic[T]):
    """One-slot mailbox, newest value wins, taken at most once."""

    __slots__ = ("_lock", "_value", "_full")

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value: T | None = None
        self._full = False

    def offer(self, value: T) -> None:
        """Leave ``value`` for the next :meth:`take` (replaces one not yet taken)."""
        with self._lock:
            self._value = value
            self._full = True

    def take(self) -> T | None:
        """The value offered since the last take, or None.

        The empty case reads one bool without the lock (the common case in a
        cycle); a value offered concurrently is then taken at the next cycle."""
        if not self._full:
            return None
        with self._lock:
            v, self._value, self._full = self._value, None, False
        return v

    @property
    def pending(self) -> bool:
        return self._full
