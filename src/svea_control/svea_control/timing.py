"""Loop-timing statistics for nodes and benchmarks (no rclpy): latency
percentiles over a sliding window, counters, achieved rate."""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np


@dataclass
class LatencyWindow:
    """The last ``size`` latencies [s]; percentiles on demand."""

    size: int = 10000
    _buf: deque = field(default_factory=deque)

    def add(self, seconds: float) -> None:
        self._buf.append(seconds)
        if len(self._buf) > self.size:
            self._buf.popleft()

    def __len__(self) -> int:
        return len(self._buf)

    def percentiles(self) -> dict[str, float]:
        """p50, p99 and max in microseconds (NaN when empty)."""
        if not self._buf:
            return {"p50_us": float("nan"), "p99_us": float("nan"), "max_us": float("nan")}
        a = np.fromiter(self._buf, dtype=float) * 1e6
        return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)),
                "max_us": float(a.max())}


    def percentiles_named(self, prefix: str) -> dict[str, float]:
        """``{prefix}_p50_us``, ``{prefix}_p99_us``, ``{prefix}_max_us``."""
        return {f"{prefix}_{k}": v for k, v in self.percentiles().items()}


@dataclass
class RateMeter:
    """Achieved event rate over the interval since the last ``read``."""

    _count: int = 0
    _t0: float = field(default_factory=time.monotonic)

    def tick(self) -> None:
        self._count += 1

    def read(self) -> float:
        now = time.monotonic()
        dt = now - self._t0
        rate = self._count / dt if dt > 0 else 0.0
        self._count, self._t0 = 0, now
        return rate
