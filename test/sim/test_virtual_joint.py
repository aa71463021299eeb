"""The HAL's joint bus against the virtual joint on python-can's ``virtual`` bus (one
process): handshakes of both shipped profiles, the sampled states equal an
independent plant integration, and each injected fault is counted with its
documented reaction, never raised."""

from __future__ import annotations

import errno
import time
import uuid
from pathlib import Path

import can
import can.interfaces.virtual  # the ENOBUFS test subclasses its bus before any rig has loaded it
import numpy as np
import pytest
import yaml

from svea_control.core.config import config_dir, load_system, resolve_config
from svea_control.hal.bus_open import open_bus
from svea_control.hal.joint_bus import Handshake, JointBus
from svea_control.hal.profile import load_profile
from svea_sim.plant import FJRPlant, PlantParams
from svea_sim.virtual_joint import FaultInjection, VirtualJoint

RATE = 1000.0
SYSTEM = load_system(resolve_config("table2_svea", "systems"))
PLANT = PlantParams.from_dict(SYSTEM.plant, 1)


def fd_profile(tmp_path: Path) -> Path:
    """dlr_bench on CAN FD: the sync, the command (8 bytes) and one 24-byte state frame
    (the three state frames' fields in one), all FD with the bit-rate switch."""
    d = yaml.safe_load((config_dir() / "can" / "dlr_bench.yaml").read_text())
    fr = d["frames"]
    state = {"id": 0x181, "sender": "device", "trigger": "sync", "dlc": 24, "fd": True, "fields": {
        **fr["motor_state"]["fields"],
        **{k: {**v, "start": v["start"] + 8} for k, v in fr["link_state"]["fields"].items()},
        **{k: {**v, "start": v["start"] + 16} for k, v in fr["joint_torque"]["fields"].items()}}}
    for name in ("motor_state", "link_state", "joint_torque"):
        del fr[name]
    fr["state"] = state
    fr["sync"]["fd"] = fr["motor_torque_cmd"]["fd"] = True
    fr["motor_torque_cmd"]["dlc"] = 8
    d["handshake"] = {w: [{**st, "expect": {"state.status": v for v in st["expect"].values()}} for st in steps]
                      for w, steps in d["handshake"].items()}
    d["faults"] = [{**f, "field": f["field"].replace("joint_torque.", "state.")} for f in d["faults"]]
    d.update(name="dlr_bench_fd_test", data_bitrate=5_000_000)
    p = tmp_path / "fd.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p


class Rig:
    def __init__(self, profile: str | Path, faults: FaultInjection | None = None, host_bus=None) -> None:
        ch = f"vj-{uuid.uuid4().hex}"
        self.profile = load_profile(profile if isinstance(profile, Path) else config_dir() / "can" / f"{profile}.yaml")
        self.dev_bus = open_bus("virtual", ch, self.profile)
        self.host_bus = host_bus(ch) if host_bus else open_bus("virtual", ch, self.profile)
        self.monitor = can.Bus(interface="virtual", channel=ch, protocol=self.dev_bus.protocol)
        self.joint = VirtualJoint(self.dev_bus, self.profile, SYSTEM.actuator, PLANT, RATE, q0=-0.1,
                                  faults=faults)
        self.joint.start()
        self.jb = JointBus(self.host_bus, self.profile, silent_cycles=5)

    def cycle(self, tau: float, wait: float = 0.05):
        self.jb.send_cycle(tau, budget_s=0.002)
        return self.jb.receive_state(time.monotonic() + wait)

    def enable(self, cycles: int = 200, period_s: float | None = 1e-3) -> Handshake:
        """Run the enable handshake for at most ``cycles`` cycles.  The handshake's clock
        advances ``period_s`` per cycle (None: the wall clock), so its timeouts do not
        depend on how fast the machine runs the cycles."""
        k = [0]
        clock = time.monotonic if period_s is None else (lambda: k[0] * period_s)
        hs = Handshake(self.profile.handshake["enable"], self.jb, clock)
        for _ in range(cycles):
            s = self.cycle(0.0, wait=5.0)   # the device answers; a loaded machine may take a while
            hs.update(s)
            k[0] += 1
            if hs.done or hs.error:
                break
        return hs

    def seen(self) -> list[can.Message]:
        """Every frame on the bus so far (a third node listening)."""
        out = []
        while (m := self.monitor.recv(timeout=0.0)) is not None:
            out.append(m)
        return out

    def close(self) -> None:
        self.joint.stop()
        self.host_bus.shutdown()
        self.dev_bus.shutdown()
        self.monitor.shutdown()


@pytest.fixture
def rig_factory():
    rigs = []

    def make(*a, **kw):
        r = Rig(*a, **kw)
        rigs.append(r)
        return r
    yield make
    for r in rigs:
        r.close()


@pytest.mark.parametrize("profile", ["dlr_bench", "cia402_cst", "fd", "dlr_bench_fd"])
def test_handshake_then_states_equal_the_plant(rig_factory, profile, tmp_path) -> None:
    rig = rig_factory(fd_profile(tmp_path) if profile == "fd" else profile)
    hs = rig.enable()
    assert hs.done and not hs.error, hs.error
    assert rig.joint.enabled
    # independent truth: the plant integrated here with the same command sequence
    plant = FJRPlant(SYSTEM.actuator, PLANT)
    x = plant.rest_state(np.array([-0.1]))
    sub = plant.substeps_for(1 / RATE)
    # the enable cycles ran the plant with zero torque from rest: it stayed at rest
    s = rig.cycle(0.0, wait=5.0)
    step = rig.profile.frame(rig.jb._cmd_frame.name).field("tau_m").scale
    prev = 0.0  # the command applied over the period that ends with this cycle's sync
    for k in range(300):
        tau = 20.0 * np.sin(k / 30.0)
        s = rig.cycle(tau, wait=5.0)   # the answer always comes; a loaded machine may take a while
        assert s is not None, rig.jb.counts
        for _ in range(sub):
            x = plant.rk4(x, np.array([prev]), np.zeros(1), 1 / RATE / sub)
        prev = round(tau / step) * step  # the command as the frame carries it
        res = 1.2e-7 if profile == "cia402_cst" else 4.9e-7
        assert s.values["q"] == pytest.approx(x[0, 0], abs=res)
        assert s.values["theta"] == pytest.approx(x[2, 0], abs=res)
        assert s.values["tau_j"] == pytest.approx(plant.tau_j(x)[0], abs=1e-4)
        assert not s.faults
    assert abs(x[0, 0] + 0.1) > 1e-3  # the command moved the link
    c = rig.jb.counts
    assert c.incomplete_cycles == 0 and c.bad_dlc == 0 and c.unknown_id == 0
    frames = [m for m in rig.seen() if not m.is_error_frame]
    ids = {f.can_id: f for f in rig.profile.frames}
    assert frames and all(m.is_fd == ids[m.arbitration_id].fd and m.bitrate_switch == ids[m.arbitration_id].brs
                          and len(m.data) == ids[m.arbitration_id].dlc for m in frames)
    if profile in ("fd", "dlr_bench_fd"):
        assert rig.dev_bus.protocol == can.CanProtocol.CAN_FD
        assert sum(m.arbitration_id == 0x181 for m in frames) >= 300 and c.esi_frames == 0
    if profile == "dlr_bench_fd":   # the command is the sync: no sync frame of its own
        assert rig.jb.command_is_sync and not any(m.arbitration_id == 0x080 for m in frames)


def test_fd_frames_flagged_error_passive_are_counted(rig_factory, tmp_path) -> None:
    rig = rig_factory(fd_profile(tmp_path), FaultInjection(error_passive_esi=True))
    got = sum(rig.cycle(0.0, wait=5.0) is not None for _ in range(20))
    assert got == 20 and rig.jb.counts.esi_frames == 20   # one state frame a cycle, each flagged


@pytest.mark.parametrize("profile", ["dlr_bench", "dlr_bench_fd"])
def test_dropped_corrupted_and_unknown_frames_are_counted(rig_factory, profile) -> None:
    rig = rig_factory(profile, FaultInjection(drop_rate=0.2, wrong_dlc_rate=0.1, unknown_id_rate=0.5, seed=3))
    got = sum(rig.cycle(0.0, wait=0.004) is not None for _ in range(300))
    c = rig.jb.counts
    # dlr_bench sends three state frames a cycle, dlr_bench_fd one: fewer cycles lose one
    lo, hi = (30, 250) if profile == "dlr_bench" else (20, 150)
    assert c.incomplete_cycles == 300 - got and lo < c.incomplete_cycles < hi
    assert c.bad_dlc > (10 if profile == "dlr_bench" else 5) and c.unknown_id > 100
    assert got > 50
    if profile == "dlr_bench_fd":   # the short frames were valid FD lengths (20 of 24 bytes)
        assert {len(m.data) for m in rig.seen() if m.arbitration_id == 0x181} == {20, 24}


@pytest.mark.parametrize("profile", ["dlr_bench", "dlr_bench_fd"])
def test_error_frames_are_decoded(rig_factory, profile) -> None:
    rig = rig_factory(profile, FaultInjection(error_frame="error_passive"))
    rig.cycle(0.0)
    rig.cycle(0.0)
    assert rig.jb.counts.error_passive == 1 and rig.jb.bus_state == "error_passive"
    rig.joint.faults.error_frame = "bus_off"
    rig.cycle(0.0)
    rig.cycle(0.0)
    assert rig.jb.counts.bus_off == 1 and rig.jb.silent() == "bus-off"
    rig.joint.faults.error_frame = "restarted"
    rig.cycle(0.0)
    rig.cycle(0.0)
    assert rig.jb.counts.restarted == 1 and rig.jb.bus_state == "active"


def test_silent_joint_is_detected_within_the_bound(rig_factory) -> None:
    rig = rig_factory("dlr_bench")
    assert rig.enable().done
    rig.joint.faults.silent = True
    n = 0
    while not rig.jb.silent():
        rig.cycle(0.0, wait=0.002)
        n += 1
        assert n <= 5
    assert "no complete state for 5 cycles" in rig.jb.silent()


def test_heartbeat_timeout(rig_factory) -> None:
    rig = rig_factory("dlr_bench")
    rig.cycle(0.0)
    time.sleep(0.15)
    rig.jb.drain()
    assert rig.jb.counts.heartbeats >= 1 and rig.jb.silent() == ""
    rig.joint.faults.silent = True
    time.sleep(0.45)
    rig.jb.drain()
    assert rig.jb.silent().startswith("no heartbeat for")


@pytest.mark.parametrize("profile", ["dlr_bench", "cia402_cst"])
def test_device_fault_is_reported_and_drops_torque(rig_factory, profile) -> None:
    rig = rig_factory(profile)
    assert rig.enable().done
    rig.joint.faults.fault = True
    s = rig.cycle(50.0)
    s = rig.cycle(50.0)
    assert s is not None and s.faults, s.raw
    assert not rig.joint.enabled and rig.joint.tau_m_applied == 0.0


def test_handshake_timeout_names_the_expectation(rig_factory) -> None:
    rig = rig_factory("cia402_cst")
    rig.joint.faults.fault = True  # a faulted drive never reaches ready-to-switch-on
    hs = rig.enable(400)   # 400 ms of handshake time (1 ms a cycle): past the 200 ms step timeout
    assert not hs.done
    # CiA 402's sequence: disable voltage, then the fault reset, which a drive with its fault still present refuses
    assert "handshake step 2/5 timed out after 200 ms: expected tpdo1.statusword & 0x4F == 0x40" in hs.error


def test_enobufs_is_retried_within_the_cycle(rig_factory) -> None:
    class Full(can.interfaces.virtual.VirtualBus):
        """A virtual bus whose tx queue is full for the first sends (as SocketCAN reports ENOBUFS)."""
        fails = 3

        def send(self, msg, timeout=None):
            if Full.fails > 0:
                Full.fails -= 1
                raise can.CanOperationError("No buffer space available", error_code=errno.ENOBUFS)
            return super().send(msg, timeout)

    rig = rig_factory("dlr_bench", host_bus=lambda ch: Full(channel=ch))
    # a budget the three retries (a 50 us sleep each) fit on a loaded machine too: the rig's
    # 2 ms did not always (the sync was then given up and the cycle had no state)
    rig.jb.send_cycle(0.0, budget_s=1.0)
    s = rig.jb.receive_state(time.monotonic() + 5.0)
    assert s is not None and rig.jb.counts.enobufs_retries == 3 and rig.jb.counts.tx_failed == 0


def test_an_answer_after_the_deadline_is_never_the_next_cycles_state(rig_factory) -> None:
    """Frames answering an earlier sync that arrive after its deadline are drained at the
    next cycle's start: taking them would shift every later state by a cycle."""
    rig = rig_factory("dlr_bench", FaultInjection(delay_s=0.02))
    assert rig.cycle(0.0, wait=0.002) is None          # the answer comes 20 ms late
    time.sleep(0.04)
    rig.joint.faults.delay_s = 0.0
    s = rig.cycle(0.0)
    assert s is not None and rig.jb.counts.late_frames == 3
    assert s.raw["joint_torque.counter"] == rig.jb.k - 1 or s.raw["joint_torque.counter"] == rig.jb.k
