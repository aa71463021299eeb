"""A small terminal progress bar for long simulations (silent when not a TTY)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Call with the completed fraction in [0, 1]; draws on ``stream`` only if it is a terminal."""

    def __init__(self, label: str, stream: TextIO | None = None, width: int = 30) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.monotonic()
        self._last = -1

    def __call__(self, frac: float) -> None:
        if not self.enabled:
            return
        pct = int(100 * min(max(frac, 0.0), 1.0))
        if pct == self._last:
            return
        self._last = pct
        fill = int(self.width * pct / 100)
        el = time.monotonic() - self.t0
        eta = el * (100 - pct) / pct if pct > 0 else 0.0
        self.stream.write(f"\r{self.label:<14} [{'#' * fill}{'.' * (self.width - fill)}] {pct:3d}% "
                          f"{el:5.1f}s elapsed, ~{eta:4.1f}s left")
        if pct >= 100:
            self.stream.write("\n")
        self.stream.flush()
