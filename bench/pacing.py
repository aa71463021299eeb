#!/usr/bin/env python3
"""The pacing floor: a bare loop on the stack's pacer (svea_control.runtime.Pacer),
doing no work, in a process of its own.  Whatever a control process achieves is
measured against this, in the same run.

    python bench/pacing.py --rate 3000 --seconds 10 [--rt-priority 80] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time


def loop(rate: float, seconds: float, rt_priority: int) -> dict:
    from svea_control.runtime import Pacer

    p = Pacer(rate)
    applied = p.start(rt_priority)
    c0 = time.process_time()
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < seconds:
            p.wait()
            p.slack()
    finally:
        p.stop()
    wall = time.monotonic() - t0
    return dict(p.stats(), scheduling=applied, cpu_percent=100.0 * (time.process_time() - c0) / wall)


def run(rate: float, seconds: float, rt_priority: int = 0) -> dict:
    """The loop in a child process (as a control process would be); its stats."""
    out = subprocess.run([sys.executable, __file__, "--child", "--rate", str(rate), "--seconds", str(seconds),
                          "--rt-priority", str(rt_priority)], capture_output=True, text=True, check=True,
                         env=dict(os.environ))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=3000.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rt-priority", type=int, default=0)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    res = loop(a.rate, a.seconds, a.rt_priority) if a.child else run(a.rate, a.seconds, a.rt_priority)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=2)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
