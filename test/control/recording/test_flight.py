"""The flight recorder (recording/flight.py): its CDR against rclpy's serializer, its ring's
bounds, a real control cycle recorded cycle for cycle and read back by rosbags, and what
it does on a write error, a full ring, a SIGKILL and a close."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from svea_control.recording.flight import (FlightRecorder, FlightRing, FlightTopics, JointStateCdr,
                                           encode_clocks)
from svea_control.recording.reader import read_raw
from svea_control.recording.recover import recover
from svea_control.recording.writer import McapRunWriter, WriterOptions

NS = "/svea"
TOPICS = FlightTopics(f"{NS}/joint_states", f"{NS}/motor_states", f"{NS}/motor_torque_cmd", f"{NS}/tau_d",
                      f"{NS}/passivity_observer", "/clock")


def rclpy_joint_state(names, ns, position=(), velocity=(), effort=()) -> bytes:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(ns), 1_000_000_000)
    m.name = list(names)
    m.position, m.velocity, m.effort = [float(x) for x in position], [float(x) for x in velocity], \
        [float(x) for x in effort]
    return serialize_message(m)


# -- the encoding -------------------------------------------------------------------------------------
def _as_read(raw: bytes, names, ns, **fields) -> None:
    """``raw`` read by rclpy's deserializer and by rosbags' (independent) CDR reader."""
    from rosbags.typesys import Stores, get_typestore
    m = deserialize_message(raw, JointState)
    r = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(raw, "sensor_msgs/msg/JointState")
    for got in (m, r):
        assert got.header.stamp.sec * 1_000_000_000 + got.header.stamp.nanosec == ns
        assert got.header.frame_id == "" and list(got.name) == list(names)
        for f in JointStateCdr.FIELDS:
            assert list(getattr(got, f)) == list(fields.get(f, []))   # exact doubles, or empty


@pytest.mark.parametrize("names", [["joint1"], ["j1", "a_longer_joint_name", "x"], ["abc", "de"]])
def test_joint_state_cdr_reads_back_exactly_in_rclpy_and_rosbags(names):
    """rclpy's serializer leaves its padding bytes uninitialised (and its buffer longer than
    the message), so the truth is what two deserializers read: every field exact."""
    rng = np.random.default_rng(len(names))
    b, n = 50, len(names)
    st = rng.integers(0, 2_000_000_000_000_000_000, b)   # int32 seconds, as builtin_interfaces/Time
    v = {f: rng.normal(0.0, 10.0, (b, n)) for f in JointStateCdr.FIELDS}
    full = JointStateCdr(names).encode(st, **v)
    effort = JointStateCdr(names, ("effort",)).encode(st, effort=v["effort"])
    for i in range(b):
        _as_read(full[i], names, st[i], **{f: v[f][i] for f in JointStateCdr.FIELDS})
        _as_read(effort[i], names, st[i], effort=v["effort"][i])
        assert len(full[i]) <= len(rclpy_joint_state(names, st[i], *(v[f][i] for f in JointStateCdr.FIELDS)))


def test_clock_cdr_is_rclpys():
    st = np.array([0, 1, 999_999_999, 1_000_000_000, 1_765_800_000_123_456_789])
    for raw, ns in zip(encode_clocks(st), st):
        m = Clock()
        m.clock.sec, m.clock.nanosec = divmod(int(ns), 1_000_000_000)
        assert raw == serialize_message(m)   # no padding in a Clock: the same bytes


def test_an_unknown_field_is_refused_by_name():
    with pytest.raises(ValueError, match="'pos'"):
        JointStateCdr(["j"], ("pos",))


# -- the ring --------------------------------------------------------------------------------------------
def test_ring_keeps_order_across_the_wrap_and_counts_what_it_drops():
    r = FlightRing(4)
    assert [r.append(k, 10 * k) for k in range(6)] == [True] * 4 + [False] * 2
    assert r.dropped == 2 and len(r) == 4
    recs, logs, _ = r.take(limit=3)
    assert recs == [0, 1, 2] and logs == [0, 10, 20]
    for k in range(6, 9):
        assert r.append(k, 10 * k)
    assert not r.append(99, 0)
    recs, logs, obs = r.take()
    assert recs == [3, 6, 7, 8] and logs == [30, 60, 70, 80] and obs == [None] * 4
    assert len(r) == 0 and r.dropped == 3


# -- a real cycle, recorded ------------------------------------------------------------------------------
def run_cycles(n_cycles: int, rec: FlightRecorder | None, keep: list | None = None):
    """The main scenario's composed chain on the simulated joint, offline, for ``n_cycles``;
    each CycleResult recorded (``keep``: with copies of its values taken at the time)."""
    from svea_control.core.observer import PassivityObserver
    from svea_control.runtime import ControlCycle, ControllerChain, ImpedanceStage, TorqueStage
    from svea_sim.joint import SimulatedJoint
    from svea_sim.runner import load_setup

    s = load_setup("table2_svea", "sim_svea_tc_df", "main")
    sim = s.simulation()
    sp = sim.signal
    obs = PassivityObserver(1, sp.dt)
    chain = ControllerChain(ImpedanceStage(sim.impedance), sp, TorqueStage(sim.torque, sp.dt, observer=obs), sp,
                            s.scenario.q_d_ns, 1)
    joint = SimulatedJoint(sim.plant, sp.rate_hz, s.scenario.q0, tau_ext=s.scenario.tau_ext_ns)
    cycle = ControlCycle(joint, chain, delay_samples=sp.delay_samples)
    for _ in range(n_cycles):
        res = cycle.step()
        o = (obs.G, obs.excess, obs.alpha) if rec is not None and rec.observer_due(res.out.tau_m is not None) else None
        if rec is not None:
            rec.record(res, res.reading.stamp_ns, o)
        if keep is not None:
            r, c = res.reading, res.out
            keep.append((r.stamp_ns, [a.copy() for a in (r.q, r.qdot, r.tau_j, r.theta, r.thetadot, r.tau_m)],
                         [a.copy() for a in (c.q_d, c.tau_d_dot, c.tau_d, c.tau_m)],
                         None if o is None else [a.copy() for a in o]))


def read_bag(path: Path) -> dict[str, list[tuple[int, object]]]:
    got: dict[str, list] = {}
    with Reader(path) as r:
        for con, t, raw in r.messages():
            cls = Clock if con.msgtype == "rosgraph_msgs/msg/Clock" else JointState
            got.setdefault(con.topic, []).append((t, deserialize_message(raw, cls)))
    return got


def ns_of(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def test_every_cycle_of_a_real_chain_is_in_the_bag_as_it_was(tmp_path):
    """3000 cycles of the main scenario (the collision at 0.5 s included): each topic has
    one message per cycle (the observer every 10th command), with the values the cycle had
    when it ran -- the ring holds references, so this also checks that nothing in the
    cycle writes its arrays afterwards."""
    w = McapRunWriter(tmp_path / "run", WriterOptions())
    rec = FlightRecorder(w, ["joint1"], TOPICS, capacity=8192)
    keep: list = []
    run_cycles(3000, rec, keep)
    rec.close()
    assert rec.counts["cycles"] == 3000 and rec.counts["dropped_ring_full"] == 0 and not rec.error
    got = read_bag(tmp_path / "run")
    assert {t: len(v) for t, v in got.items()} == {TOPICS.joint_states: 3000, TOPICS.motor_states: 3000,
                                                   TOPICS.tau_d: 3000, TOPICS.motor_torque_cmd: 3000,
                                                   TOPICS.passivity_observer: 300, "/clock": 3000}
    by_stamp = {st: (r, c, o) for st, r, c, o in keep}
    for (t, js), (_, ms), (_, td), (_, cmd) in zip(got[TOPICS.joint_states], got[TOPICS.motor_states],
                                                   got[TOPICS.tau_d], got[TOPICS.motor_torque_cmd]):
        r, c, _ = by_stamp[ns_of(js)]
        assert t == ns_of(js) == ns_of(ms) == ns_of(td) == ns_of(cmd)     # log time: the stamp (lockstep)
        assert list(js.name) == ["joint1"]
        assert [js.position[0], js.velocity[0], js.effort[0]] == [r[0][0], r[1][0], r[2][0]]
        assert [ms.position[0], ms.velocity[0], ms.effort[0]] == [r[3][0], r[4][0], r[5][0]]
        assert [td.position[0], td.velocity[0], td.effort[0]] == [c[0][0], c[1][0], c[2][0]]
        assert list(cmd.position) == [] and list(cmd.velocity) == [] and list(cmd.effort) == [c[3][0]]
    for t, ob in got[TOPICS.passivity_observer]:
        o = by_stamp[ns_of(ob)][2]
        assert [ob.position[0], ob.velocity[0], ob.effort[0]] == [o[0][0], o[1][0], o[2][0]]
    assert [ns_of(js) for _, js in got[TOPICS.joint_states]] == [k[0] for k in keep]   # in order, each once
    assert max(abs(js.position[0]) for _, js in got[TOPICS.joint_states]) > 0.01        # it did move
    # and svea-analyze's own reader decodes it as the recorder node's files
    series = read_raw(tmp_path / "run").joint_states(TOPICS.joint_states)
    np.testing.assert_array_equal(series.position[:, 0], [k[1][0][0] for k in keep])


def test_low_rate_messages_go_in_by_log_time(tmp_path):
    w = McapRunWriter(tmp_path / "run", WriterOptions())
    rec = FlightRecorder(w, ["joint1"], TOPICS, capacity=1024)
    run_cycles(30, rec)
    q_d = rclpy_joint_state(["joint1"], 5_000_000, position=[0.1])
    rec.submit(f"{NS}/q_d", q_d, 5_000_000, "sensor_msgs/msg/JointState", "[]")
    rec.close()
    with Reader(tmp_path / "run") as r:
        seq = [(c.topic, t) for c, t, _ in r.messages()]
    assert (f"{NS}/q_d", 5_000_000) in seq
    assert [t for _, t in seq] == sorted(t for _, t in seq)
    assert rec.counts["low_rate"] == 1


def test_the_writer_thread_runs_nicer_than_the_cycle(tmp_path):
    # Linux schedules threads one by one: the writer's niceness is raised, the caller's is not
    import os
    import threading

    mine = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    rec = FlightRecorder(McapRunWriter(tmp_path / "run", WriterOptions()), ["joint1"], TOPICS, capacity=64,
                         flush_period=0.01, nice=5)
    rec.start()
    try:
        tid = rec._thread.native_id
        seen = []
        for _ in range(200):   # the thread lowers itself as it starts
            seen.append(int(open(f"/proc/self/task/{tid}/stat").read().rsplit(")", 1)[1].split()[16]))
            if seen[-1] == min(19, mine + 5):
                break
            threading.Event().wait(0.01)
        assert seen[-1] == min(19, mine + 5), seen
        assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == mine
    finally:
        rec.close()


# -- what it never does: wait, or raise into the cycle ------------------------------------------------------
def test_a_full_ring_drops_and_counts_and_the_rest_is_recorded(tmp_path):
    w = McapRunWriter(tmp_path / "run", WriterOptions())
    rec = FlightRecorder(w, ["joint1"], TOPICS, capacity=100)   # no thread: nobody empties it
    run_cycles(250, rec)
    assert rec.counts["dropped_ring_full"] == 150
    rec.close()
    assert rec.stats()["dropped_ring_full"] == 150
    assert len(read_bag(tmp_path / "run")[TOPICS.joint_states]) == 100


CHILD = textwrap.dedent("""
    import json, resource, signal, sys, time
    from pathlib import Path
    sys.path.insert(0, {test_dir!r})
    from test_flight import TOPICS, run_cycles
    from svea_control.recording.flight import FlightRecorder
    from svea_control.recording.writer import McapRunWriter, WriterOptions
    mode, out = sys.argv[1], Path(sys.argv[2])
    if mode == "full":   # the file may grow to 300 kB: then every write fails with EFBIG, as on a full disk
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))
    rec = FlightRecorder(McapRunWriter(out, WriterOptions(compression="none")), ["joint1"], TOPICS,
                         capacity=100_000, flush_period=0.02)
    rec.start()
    t0, n = time.monotonic(), 0
    while time.monotonic() - t0 < {seconds}:
        run_cycles(300, rec)
        n += 300
        print(json.dumps({{"cycles": n, "flushed_cycles": rec.counts["cycles"], "error": rec.error}}), flush=True)
        time.sleep(0.01)
    rec.close()
    print(json.dumps({{"cycles": n, "flushed_cycles": rec.counts["cycles"], "error": rec.error,
                      "done": True}}), flush=True)
""")


def child(tmp_path: Path, mode: str, seconds: float) -> subprocess.Popen:
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(test_dir=str(Path(__file__).parent), seconds=seconds))
    return subprocess.Popen([sys.executable, str(script), mode, str(tmp_path / "run")], stdout=subprocess.PIPE,
                            text=True)


def test_a_full_disk_stops_the_recording_with_the_file_named_and_the_cycle_runs_on(tmp_path):
    p = child(tmp_path, "full", 4.0)
    try:
        out, _ = p.communicate(timeout=120)
    finally:
        p.kill()
    lines = [json.loads(x) for x in out.splitlines()]
    assert p.returncode == 0 and lines[-1].get("done")
    last = lines[-1]
    assert "run_0.mcap" in last["error"] and "too large" in last["error"].lower()
    assert last["cycles"] > last["flushed_cycles"]   # cycles went on after the recording stopped
    assert any(x["error"] for x in lines[:-1])        # the error was there while it still ran


def test_a_sigkill_keeps_every_flushed_cycle(tmp_path):
    p = child(tmp_path, "kill", 60.0)
    flushed = 0
    try:
        assert p.stdout is not None
        for line in p.stdout:
            flushed = json.loads(line)["flushed_cycles"]
            if flushed > 3000:
                break
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        p.kill()
    part = tmp_path / "run" / "run_0.mcap"
    rep = recover(part, tmp_path / "recovered.mcap")
    assert not rep.complete
    assert rep.per_topic[TOPICS.joint_states] >= flushed > 0
