"""svea-bringup and signals: Ctrl-C stops every process it started and exits 130; and
``bringup.run`` called inside another program (here pytest) leaves that program's
SIGINT/SIGTERM handling as it was."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import svea_sim.bringup as bringup
from svea_sim.bringup import RunConfig

from graph_util import short_scenario, wait_for


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:   # a zombie of ours is gone for this purpose
        return "zombie" not in open(f"/proc/{pid}/status").read().lower()
    except OSError:
        return False


def test_ctrl_c_stops_every_child_and_exits_130(domain, tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # a shell that runs a job in the background starts it with SIGINT ignored, and the
    # disposition is inherited: give the child the default, as a terminal's Ctrl-C finds it
    p = subprocess.Popen([sys.executable, "-m", "svea_sim.bringup", "--mode", "lockstep", "--out", str(tmp_path / "o")],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines: list[str] = []
    pids: list[int] = []
    try:
        for line in p.stdout:
            lines.append(line)
            if line.startswith("started "):
                break
        pids += [int(x) for x in re.findall(r"pid (\d+)", "".join(lines))]
        assert pids, lines
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        rest = p.communicate(timeout=30)[0]
        assert p.returncode == 130, "".join(lines) + rest
        assert "interrupted" in rest
        wait_for(lambda: not any(alive(x) for x in pids), 10.0, 0.1, "the children to be gone")
    finally:   # whatever failed, nothing this test started runs on
        if p.poll() is None:
            p.kill()
            p.wait()
        for x in pids:
            if alive(x):
                os.kill(x, signal.SIGKILL)


def test_run_inside_another_program_keeps_its_signal_handlers(domain, tmp_path):
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    s = bringup.run(RunConfig(mode="lockstep", rate_hz=3000.0, scenario=str(short_scenario(tmp_path / "s.yaml", 0.3)),
                              out=tmp_path / "run", deployment="composed", mcap=False, timeout=120.0),
                    log=lambda *_: None)
    assert s["completed"]
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
