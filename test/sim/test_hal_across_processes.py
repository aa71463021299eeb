"""The HAL and the virtual joint in two processes over python-can's udp_multicast,
inside ``unshare -n`` so that nothing can leave loopback (ENVIRONMENT.md: the
interface binds every interface otherwise)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
NETNS = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$@\""


@pytest.mark.skipif(shutil.which("unshare") is None or os.geteuid() != 0,
                    reason="needs unshare -n (root) for a loopback-only network namespace")
def test_hal_and_virtual_joint_in_two_processes() -> None:
    cmd = ["unshare", "-n", "sh", "-c", NETNS, "sh", sys.executable, str(HERE / "hal_across_processes.py")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["device_started"].startswith("virtual joint: dlr_bench on udp_multicast")
    assert out["enabled"] and not out["handshake_error"], out
    # udp_multicast is lossy: most cycles complete, and those agree with the plant
    assert out["complete"] >= 0.8 * out["cycles"], out
    assert out["max_dq"] < 1e-6 and out["moved"] > 1e-3, out
    assert out["device_exit"] == 0, out
