"""A SIGKILLed node's Fast DDS segments are removed after it ended, and nobody else's:
real node processes (the session's domain, loopback only)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from svea_control.dds_shm import SHM, in_use, remove_orphans, segments_of

NODE = "import rclpy, time; rclpy.init(); n = rclpy.create_node('shm_probe'); print('up', flush=True); time.sleep(60)"


def start() -> subprocess.Popen:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")   # session domain (conftest)
    p = subprocess.Popen([sys.executable, "-c", NODE], env=env, stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "up"
    return p


def test_only_the_killed_process_segments_go() -> None:
    a, b = start(), start()
    sb: set = set()
    try:
        deadline = time.monotonic() + 10.0
        while not (segments_of(a.pid) and segments_of(b.pid)) and time.monotonic() < deadline:
            time.sleep(0.05)
        sa, sb = segments_of(a.pid), segments_of(b.pid)
        assert sa and sb and not sa & sb, (sa, sb)
        assert all(s.parent == SHM and not s.name.startswith("fastrtps_port") for s in sa | sb)
        assert remove_orphans(sa) == []            # a still uses them: nothing goes
        a.kill()
        a.wait(5.0)
        assert all(s.exists() for s in sa if not s.name.endswith("_el")), sa    # SIGKILL left them behind
        removed = remove_orphans(sa | sb)          # b is alive: its segments stay
        assert set(removed) <= sa and not any(s.exists() for s in sa), (removed, sa)
        assert all(s.exists() for s in sb) and sb <= in_use()
    finally:
        segs = set()
        for p in (a, b):
            if p.poll() is None:
                segs |= segments_of(p.pid)
                p.kill()
                p.wait(5.0)
        remove_orphans(segs)                       # what this test's own kills left
