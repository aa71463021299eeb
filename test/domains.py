"""ROS domain IDs claimed machine-wide, so that test sessions running at the same time
(two clones, a stress run beside `make test`) never share a DDS domain: a domain is
claimed by an exclusive flock on a file in the temp directory, held until released or
until the process ends (the kernel drops the lock even on SIGKILL)."""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

DOMAINS = 101                      # Fast DDS on Linux accepts 0..101; 0 stays for others
LOCK_DIR = Path(tempfile.gettempdir())
_claims: dict[int, int] = {}


def claim_domain(start: int) -> int:
    """The first domain from ``start`` on (wrapping in 1..101) that no process on this
    machine holds; raises RuntimeError when all are held."""
    for k in range(DOMAINS):
        did = (start - 1 + k) % DOMAINS + 1
        if did in _claims:
            continue
        fd = os.open(LOCK_DIR / f"svea-ros-domain-{did}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _claims[did] = fd
        return did
    raise RuntimeError(f"no free ROS domain: all {DOMAINS} are held by processes on this machine")


def release_domain(did: int) -> None:
    fd = _claims.pop(did, None)
    if fd is not None:
        os.close(fd)
