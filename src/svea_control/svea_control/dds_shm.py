"""Fast DDS shared-memory segments a killed process leaves in /dev/shm.

Each Fast DDS participant creates a segment ``/dev/shm/fastrtps_<id>`` and holds its
lock file ``fastrtps_<id>_el`` open (its peers map the segment too, but never hold the
lock); a process that ends normally removes both, one killed by SIGKILL cannot.
:func:`segments_of` reads a live process's own segments from its open files; :func:`remove_orphans` later removes those of them that no
live process uses any more.  Nothing else is ever touched: not other processes'
segments, not the shared port segments (``fastrtps_port*``), nothing by pattern.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

SHM = Path("/dev/shm")
PREFIX = "fastrtps_"


def _own(name: str) -> bool:
    return name.startswith(PREFIX) and not name.startswith(PREFIX + "port")


def _owned_by(pid: int | str) -> set[Path]:
    """The segments whose lock file ``pid`` holds open: its own (peers map a participant's
    segment to write into it, but only the owner holds the lock)."""
    out: set[Path] = set()
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return out
    for fd in fds:
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        p = Path(target)
        if p.parent == SHM and _own(p.name) and p.name.endswith("_el"):
            out |= {p, p.with_name(p.name[:-3])}
    return out


def segments_of(pid: int) -> set[Path]:
    """The Fast DDS participant segments (and their lock files) process ``pid`` owns now."""
    return _owned_by(pid)


def in_use() -> set[Path]:
    """Every participant segment whose owner is a live process (that this user may inspect)."""
    used: set[Path] = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            used |= _owned_by(entry)
    return used


def remove_orphans(segments: Iterable[Path]) -> list[Path]:
    """Remove those of ``segments`` (from :func:`segments_of` of processes that have
    ended) that no live process uses; returns what was removed."""
    segments = {Path(s) for s in segments if _own(Path(s).name) and Path(s).parent == SHM}
    if not segments:
        return []
    used = in_use()
    removed = []
    for s in sorted(segments - used):
        try:
            s.unlink()
            removed.append(s)
        except FileNotFoundError:
            pass
        except OSError:
            continue
    return removed


def remove_own() -> list[Path]:
    """This process's own segments, removed right before it ends without the DDS teardown
    (os._exit): nobody else can tell they are orphans once it is gone."""
    removed = []
    for s in sorted(segments_of(os.getpid())):
        try:
            s.unlink()
            removed.append(s)
        except OSError:
            pass
    return removed
