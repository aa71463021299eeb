"""CanJoint, the CAN joint behind the cycle's joint interface, against a device written
here from the dlr_bench profile's frame table, on python-can's virtual bus (its own
thread, answering each sync).  Lockstep waits (no deadline within the period) keep the
exchange independent of machine load, except where the fallback at the sync is tested."""

from __future__ import annotations

import math
import threading
import time

import can
import numpy as np
import pytest

from svea_control.core.config import config_dir
from svea_control.hal.can_joint import CanJoint
from svea_control.hal.codec import decode, encode
from svea_control.hal.joint_bus import JointBus
from svea_control.hal.profile import load_profile
from svea_control.runtime import ControlCycle

PROFILE = load_profile(config_dir() / "can" / "dlr_bench.yaml")
RATE = 1000.0
TAU_MAX = 20.0


class Device:
    """Answers each sync with the state in :attr:`state`; status 2 after control.command 1,
    0 after 0; records every torque command it receives."""

    def __init__(self, channel: str) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.state = {"theta": 0.1, "thetadot": 0.2, "q": 0.09, "qdot": 0.3, "tau_j": 1.5}
        self.status = 0
        self.answer = True
        self.commands: list[float] = []
        self.syncs = 0
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _send(self, name: str, values: dict) -> None:
        fr = PROFILE.frame(name)
        self.bus.send(can.Message(arbitration_id=fr.can_id, data=encode(fr, values)[0], is_extended_id=False))

    def _run(self) -> None:
        by_id = PROFILE.by_id()
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None:
                continue
            fr = by_id.get(msg.arbitration_id)
            if fr is None:
                continue
            if fr.name == "control":
                self.status = 2 if decode(fr, bytes(msg.data))["command"] == 1 else 0
            elif fr.name == "motor_torque_cmd":
                self.commands.append(decode(fr, bytes(msg.data))["tau_m"])
            elif fr.name == "sync":
                self.syncs += 1
                if not self.answer:
                    continue
                s = self.state
                self._send("motor_state", {"theta": s["theta"], "thetadot": s["thetadot"]})
                self._send("link_state", {"q": s["q"], "qdot": s["qdot"]})
                self._send("joint_torque", {"tau_j": s["tau_j"], "status": self.status, "fault": 0, "counter": 0})

    def close(self) -> None:
        self._stop.set()
        self._t.join(2.0)
        self.bus.shutdown()


@pytest.fixture
def rig(request):
    channel = f"can-joint-{request.node.name}"
    dev = Device(channel)
    host = can.Bus(interface="virtual", channel=channel)
    jb = JointBus(host, PROFILE, silent_cycles=3)
    joint = CanJoint(jb, RATE, TAU_MAX, 400.0, lockstep_timeout=2.0)
    yield joint, dev
    dev.close()
    host.shutdown()


def enable(joint: CanJoint) -> None:
    joint.start_handshake("enable")
    for _ in range(20):
        joint.poll()
        if joint.handshake_result is not None:
            break
    assert joint.handshake_result == ("enable", True, "enabled"), joint.handshake_result
    assert joint.enabled


def wait_commands(dev: Device, n: int) -> list[float]:
    for _ in range(200):
        if len(dev.commands) >= n:
            break
        threading.Event().wait(0.01)
    return dev.commands


def test_reading_carries_the_frames_values_and_the_cycle_stamp(rig) -> None:
    joint, dev = rig
    r = joint.read()
    assert r is not None and r.k == 0 and r.stamp_ns == 0
    res = PROFILE.frame("motor_state").field("theta").scale
    assert abs(r.theta[0] - 0.1) <= res and abs(r.q[0] - 0.09) <= res
    assert r.thetadot[0] == pytest.approx(0.2, abs=1e-6) and r.qdot[0] == pytest.approx(0.3, abs=1e-6)
    assert r.tau_j[0] == pytest.approx(1.5, abs=1e-4) and r.tau_m[0] == 0.0
    r2 = joint.read()
    assert r2.k == 1 and r2.stamp_ns == 1_000_000


def test_nothing_but_zero_reaches_the_motor_before_the_enable_handshake(rig) -> None:
    joint, dev = rig
    joint.read()
    joint.write(np.array([5.0]))
    assert wait_commands(dev, 1) == [0.0]
    enable(joint)
    joint.read()
    joint.write(np.array([5.0]))
    joint.read()
    joint.write(np.array([1e3]))     # clamped to tau_m_max, counted
    assert wait_commands(dev, 3)[1:] == [pytest.approx(5.0), pytest.approx(TAU_MAX)]
    assert joint.counts["clamped"] == 1


def test_one_answer_per_state(rig) -> None:
    joint, dev = rig
    enable(joint)
    r = joint.read()
    assert joint.answer(r.stamp_ns, 2.0)
    assert not joint.answer(r.stamp_ns, 3.0)          # answered already
    assert not joint.answer(r.stamp_ns - 1, 3.0)      # not the newest state
    assert wait_commands(dev, 1) == [pytest.approx(2.0)]
    r = joint.read()
    assert r.tau_m[0] == pytest.approx(2.0)           # what the motor held over the last period


def test_an_implausible_state_is_refused_and_latches_a_fault(rig) -> None:
    joint, dev = rig
    enable(joint)
    joint.read()
    dev.state["q"] = 0.09 + 0.2                        # an encoder step of 0.2 rad in one cycle
    assert joint.read() is None
    assert joint.counts["implausible"] == 1 and "q jumped" in joint.fault and not joint.enabled
    dev.state["q"] = 0.09
    r = joint.read()
    joint.write(np.array([4.0]))
    assert r is not None and wait_commands(dev, 1)[-1] == 0.0     # latched until the next enable
    enable(joint)
    assert joint.fault == ""


def test_a_silent_joint_is_a_fault_after_silent_cycles(rig) -> None:
    joint, dev = rig
    joint.lockstep_timeout = 0.02
    enable(joint)
    joint.read()
    dev.answer = False
    ks = []
    for _ in range(3):
        assert joint.read() is None
        ks.append(joint.k)
    assert ks == [2, 3, 4]                             # the cycle counts on without a state
    assert joint.fault.startswith("joint silent: no complete state for 3 cycles")
    assert joint.counts["no_state"] == 3 and not joint.enabled


def test_the_sync_carries_the_fallback_when_the_last_state_was_not_answered(request) -> None:
    channel = f"can-joint-{request.node.name}"
    dev = Device(channel)
    host = can.Bus(interface="virtual", channel=channel)
    try:
        joint = CanJoint(JointBus(host, PROFILE, silent_cycles=3), RATE, TAU_MAX, 400.0, rx_budget=0.9)
        joint.lockstep_timeout = 2.0
        enable(joint)
        joint.lockstep_timeout = None                  # realtime: the sync may carry a command
        # each cycle's tick 2 s ahead: the receive deadline leaves the device thread all the
        # time it needs on a loaded machine (the state still ends the wait as soon as it is in)
        late_tick = lambda: time.monotonic() + 2.0     # noqa: E731
        joint.prepare(late_tick(), 3.0)
        joint.read()                                   # nothing answered yet: the fallback goes out
        assert joint.counts["sent_at_sync"] == 1
        joint.write(np.array([1.0]))
        joint.prepare(late_tick(), 3.0)
        joint.read()                                   # answered: the sync carries nothing
        assert joint.counts["sent_at_sync"] == 1 and joint.counts["sent_on_answer"] == 1
        joint.sto = True                               # safe torque off: zero at the sync, even if answered
        joint.write(np.array([1.0]))
        joint.prepare(late_tick(), 3.0)
        joint.read()
        cmds = wait_commands(dev, 4)
        assert cmds[:2] == [pytest.approx(3.0), pytest.approx(1.0)] and cmds[-1] == 0.0
    finally:
        dev.close()
        host.shutdown()


def test_control_cycle_closes_the_loop_through_the_can_joint(rig) -> None:
    """ControlCycle on CanJoint: each state is answered once, by the chain's command."""
    joint, dev = rig
    enable(joint)

    class Chain:
        def __init__(self) -> None:
            self.seen: list[int] = []

        def update(self, r):
            self.seen.append(r.k)
            return type("Out", (), {"tau_m": np.array([0.5 * r.k])})()

    chain = Chain()
    cyc = ControlCycle(joint, chain)   # type: ignore[arg-type]
    for _ in range(4):
        res = cyc.step()
        assert res is not None and math.isfinite(res.tau_m[0])
    cmds = wait_commands(dev, 4)
    assert chain.seen == [0, 1, 2, 3]     # the handshake's exchanges do not advance the cycle
    assert cmds == [pytest.approx(0.5 * k) for k in chain.seen]


FD_PROFILE = load_profile(config_dir() / "can" / "dlr_bench_fd.yaml")


class CommandSyncDevice:
    """dlr_bench_fd's device side: each motor_torque_cmd is the sync; it answers with the
    one CAN FD state frame (the counter echoing the command's) and records the torque."""

    def __init__(self, channel: str) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel, protocol=can.CanProtocol.CAN_FD)
        self.status = 0
        self.commands: list[float] = []
        self.frames: list[can.Message] = []
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        by_id = FD_PROFILE.by_id()
        state = FD_PROFILE.frame("state")
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None:
                continue
            self.frames.append(msg)
            fr = by_id.get(msg.arbitration_id)
            if fr is not None and fr.name == "control":
                self.status = 2 if decode(fr, bytes(msg.data))["command"] == 1 else 0
            elif fr is not None and fr.name == "motor_torque_cmd":
                cmd = decode(fr, bytes(msg.data))
                self.commands.append(cmd["tau_m"])
                data, _ = encode(state, {"theta": 0.1, "q": 0.09, "tau_j": 1.5, "status": self.status,
                                         "counter": cmd["counter"]})
                self.bus.send(can.Message(arbitration_id=state.can_id, data=data, is_extended_id=False, is_fd=True,
                                          bitrate_switch=True))

    def close(self) -> None:
        self._stop.set()
        self._t.join(2.0)
        self.bus.shutdown()


def test_where_the_command_is_the_sync_each_answer_goes_out_with_the_next_sync(request) -> None:
    channel = f"can-joint-{request.node.name}"
    dev = CommandSyncDevice(channel)
    host = can.Bus(interface="virtual", channel=channel, protocol=can.CanProtocol.CAN_FD)
    try:
        jb = JointBus(host, FD_PROFILE, silent_cycles=3)
        assert jb.command_is_sync and FD_PROFILE.sync_frame is FD_PROFILE.frame("motor_torque_cmd")
        joint = CanJoint(jb, RATE, TAU_MAX, 400.0, lockstep_timeout=2.0)
        enable(joint)
        n0 = len(dev.commands)
        readings = []
        for k, tau in enumerate((2.0, -3.0, 4.0, 0.5)):
            r = joint.read()
            assert r is not None
            readings.append(r)
            assert joint.answer(r.stamp_ns, tau)
            time.sleep(0.05)
            # the answer is held: nothing went out between the syncs
            assert len(dev.commands) == n0 + k + 1, dev.commands
        joint.read()
        # sync j carried the answer to reading j - 1 (the first one after the enable: zero)
        assert wait_commands(dev, n0 + 5)[n0:] == [0.0, pytest.approx(2.0), pytest.approx(-3.0), pytest.approx(4.0),
                                                   pytest.approx(0.5)]
        # each reading reports the torque held over the period its sync ended: that of the sync before
        assert [float(r.tau_m[0]) for r in readings] == [0.0, 0.0, pytest.approx(2.0), pytest.approx(-3.0)]
        assert jb.counts.counter_mismatch == 0 and jb.counts.incomplete_cycles == 0
        cmds = [m for m in dev.frames if m.arbitration_id == 0x101]
        assert cmds and all(m.is_fd and m.bitrate_switch and len(m.data) == 8 for m in cmds)
        assert not any(m.arbitration_id == 0x080 for m in dev.frames)     # no sync frame of its own
    finally:
        dev.close()
        host.shutdown()


def test_a_host_stall_is_not_taken_for_a_lost_heartbeat():
    """The heartbeat (dlr_bench: 300 ms) is missing only for time the host watched: after the
    host itself stalled for a second (a starved process), the joint's heartbeat has the whole
    timeout again before it counts as lost; a joint that then stays quiet is still caught."""
    t = [0.0]
    bus = can.Bus(interface="virtual", channel="hb-stall")
    try:
        jb = JointBus(bus, PROFILE, clock=lambda: t[0])
        for _ in range(25):                       # 100 ms of 4 ms cycles, heartbeat at 0
            t[0] += 0.004
            jb.open_cycle()
        assert jb.silent() == ""
        t[0] += 1.0                               # the host stalls for a second
        jb.open_cycle()
        assert jb.silent() == ""                  # it has not watched the joint meanwhile
        while t[0] < 1.40:
            t[0] += 0.004
            jb.open_cycle()
        assert jb.silent().startswith("no heartbeat for 1"), jb.silent()   # 300 ms watched: lost
        # a host that keeps cycling catches a missing heartbeat after the timeout itself
        t[0] = 0.0
        jb = JointBus(bus, PROFILE, clock=lambda: t[0])
        while t[0] < 0.296:
            t[0] += 0.004
            jb.open_cycle()
            assert jb.silent() == "", t[0]
        t[0] += 0.008
        jb.open_cycle()
        assert jb.silent().startswith("no heartbeat for 30")
    finally:
        bus.shutdown()
