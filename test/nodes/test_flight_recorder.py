"""The flight recorder in the control process (control_node with ``record: true``): every
cycle of a realtime run in the bag after SIGINT, as rosbags reads it; and a full disk or an
unwritable path stop the recording with the reason while the loop runs on."""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from graph_util import Proc, set_one, write_params

ROOT = Path(__file__).resolve().parents[2]
SIM_MAIN = ROOT / "config" / "ros" / "sim_main.yaml"
MODULE = "svea_control.nodes.control_node"


def start(procs, tmp_path: Path, output: str, compression: str = "zstd", fsize: int | None = None) -> Proc:
    params = write_params(tmp_path / "record.yaml", {
        "/**/control_node": {"ros__parameters": {"record": True}},
        "/**/recorder": {"ros__parameters": {"output": output, "compression": compression, "flush_period": 0.05}}})
    cmd = [sys.executable, "-m", MODULE, "--ros-args", "--params-file", str(SIM_MAIN), "--params-file", str(params)]

    def limit() -> None:   # the file may grow to fsize: then every write fails (EFBIG), as on a full disk
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    log = tmp_path / "stack.log"
    with open(log, "w") as fh:
        p = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=procs.env(),
                             preexec_fn=limit if fsize else None)
    proc = Proc("stack", p, log)
    procs.procs.append(proc)
    return proc


def summaries(proc: Proc) -> dict[str, dict]:
    from svea_control.nodes.common import SUMMARY_TAG
    out = {}
    for line in proc.output().splitlines():
        if line.startswith(SUMMARY_TAG):
            d = json.loads(line[len(SUMMARY_TAG):])
            out[d["node"]] = d
    return out


def run_for(procs, proc: Proc, seconds: float) -> dict[str, dict]:
    time.sleep(seconds)
    codes = procs.stop([proc], timeout=20.0)
    assert codes == {"stack": 0}, procs.describe()
    return summaries(proc)


def test_every_cycle_of_a_realtime_run_is_in_the_bag_after_sigint(procs, ros, tmp_path):
    proc = start(procs, tmp_path, str(tmp_path / "run"))
    ic = ros.param_client("/svea/impedance_controller")
    assert set_one(ros, ic, "damping", [25.0]).successful   # a tuning step: a parameter event, recorded
    s = run_for(procs, proc, 3.0)
    rec, tq = s["/svea/recorder"], s["/svea/torque_controller"]
    fl = rec["flight"]
    assert rec["error"] == "" and fl["dropped_ring_full"] == 0 and fl["write_errors"] == 0, rec
    with Reader(tmp_path / "run") as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        js = [(t, deserialize_message(raw, JointState)) for c, t, raw in r.messages(
            connections=[c for c in r.connections if c.topic == "/svea/joint_states"])]
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in js])
    # every cycle is in the file, once, in order, from cycle 0 (stamps on the 3 kHz grid)
    assert counts["/svea/joint_states"] == counts["/svea/motor_states"] == counts["/svea/tau_d"] == \
        counts["/svea/motor_torque_cmd"] == fl["cycles"] > 3000, (counts, fl)
    k = np.rint((stamps - stamps[0]) * 3000.0 * 1e-9).astype(int)
    assert np.all(np.diff(k) >= 1) and np.all(np.abs((stamps - stamps[0]) - k * 1e9 / 3000.0) < 2.0)
    assert [t for t, _ in js] == sorted(t for t, _ in js)     # log times: the cycles' ends, in order
    # live topics: every third cycle (publish_rate_hz 1 kHz), the rest only in the bag
    # (one residue class of the cycle numbers: k counts from the first recorded cycle)
    assert tq["commands"] in np.bincount(k % 3).tolist(), (tq["commands"], np.bincount(k % 3))
    assert counts["/svea/passivity_observer"] == fl["cycles"] // 10
    assert counts.get("/parameter_events", 0) >= 1 and counts.get("/diagnostics", 0) >= 1, counts
    assert rec["parameter_snapshots"] >= 3, rec


def test_a_full_disk_stops_the_recording_and_the_loop_runs_on(procs, ros, tmp_path):
    proc = start(procs, tmp_path, str(tmp_path / "run"), compression="none", fsize=300_000)
    ros.wait_diag("/svea/recorder", lambda d: bool(d.get("error")), timeout=30.0,
                  what="the recorder to report the full disk")
    # the loop runs on after the recording stopped: 2000 more commands (2 s of live
    # publishing at 1 kHz on a quiet machine) are answered after that report
    n_stop = ros.next_diag("/svea/torque_controller")["commands"]
    ros.wait_diag("/svea/torque_controller", lambda d: d["commands"] > n_stop + 2000, timeout=60.0,
                  what="the loop to run on after the recording stopped")
    s = run_for(procs, proc, 0.0)
    rec, tq = s["/svea/recorder"], s["/svea/torque_controller"]
    assert "run_0.mcap" in rec["error"] and "too large" in rec["error"].lower(), rec
    assert rec["write_errors"] >= 1
    assert tq["commands"] > n_stop + 2000, (tq, n_stop)


def test_an_unwritable_path_is_reported_and_the_loop_runs(procs, tmp_path):
    proc = start(procs, tmp_path, "/proc/svea-no-such-dir/run")
    s = run_for(procs, proc, 3.0)
    rec, tq = s["/svea/recorder"], s["/svea/torque_controller"]
    assert "/proc/svea-no-such-dir/run" in rec["error"], rec
    assert tq["commands"] > 1000, tq


def test_a_bringup_whose_recorder_never_reads_the_set_points_ends_with_the_reason(domain, tmp_path):
    # the scenario driver waits for every set-point reader, the recorder's included; a
    # recorder that never subscribes (as when its recording failed before it did: here the
    # control process is told not to record) must end the run after schedule_timeout, naming
    # what it waited for, not after the whole run's timeout in silence
    from svea_sim.bringup import RunConfig, run

    from graph_util import short_scenario

    cfg = RunConfig(mode="realtime", rate_hz=500.0, controller="sim_svea_tc_df_500hz", record=False, mcap=True,
                    scenario=str(short_scenario(tmp_path / "short.yaml")), out=tmp_path / "o",
                    schedule_timeout=4.0, extra={"control_node": {"record": False}})
    t0 = time.monotonic()
    s = run(cfg, log=lambda *_: None)
    assert not s["completed"]
    assert "q_d lacks 1 reader(s)" in s["schedule_error"] and "recorder" in s["schedule_error"], s
    assert s["clean_shutdown"], s["exit_codes"]
    assert time.monotonic() - t0 < 90.0   # the run's own timeout would be 120 s and more
