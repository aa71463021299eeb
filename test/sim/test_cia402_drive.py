"""CiA 402 bring-up through ``canopen`` against the virtual drive (``canopen``'s local
node) on python-can's ``virtual`` bus: what the host sets lands in the drive's object
dictionary, the drive's own PDO layout equals the profile's, the states equal an
independent plant integration, and each drive fault -- EMCY on an over-current, a lost
heartbeat, a drive that refuses mode 10, a wrong PDO mapping, a wrong scale, no drive --
is named, with zero torque and the latch."""

from __future__ import annotations

import dataclasses
import struct
import time
import uuid

import can
import numpy as np
import pytest
import yaml

from svea_control.core.config import config_dir, load_system, resolve_config
from svea_control.hal.can_joint import CanJoint
from svea_control.hal.cia402 import Cia402Error, bring_up
from svea_control.hal.joint_bus import JointBus
from svea_control.hal.profile import load_profile, profile_from_dict
from svea_sim.cia402_drive import Cia402VirtualJoint
from svea_sim.plant import FJRPlant, PlantParams

RATE = 1000.0
SYSTEM = load_system(resolve_config("table2_svea", "systems"))
PLANT = PlantParams.from_dict(SYSTEM.plant, 1)
TAU_M_MAX = float(SYSTEM.actuator.tau_m_max[0])
CAN = config_dir() / "can"
PROFILE = load_profile(CAN / "cia402_cst.yaml")
# tests not about the heartbeat: a starved machine must not delay a heartbeat into a fault
PATIENT = dataclasses.replace(PROFILE, heartbeat_timeout_ms=5000.0)


class Bench:
    """The drive in its thread and the host's bus on one virtual channel (plus a listener)."""

    def __init__(self, profile=PROFILE, drive_profile=None, lockstep: bool = True, **drive) -> None:
        ch = f"cia402-{uuid.uuid4().hex}"
        self.profile = profile
        self.host = can.Bus(interface="virtual", channel=ch)
        self.dev = can.Bus(interface="virtual", channel=ch)
        self.monitor = can.Bus(interface="virtual", channel=ch)
        self.drive = Cia402VirtualJoint(self.dev, drive_profile or profile, SYSTEM.actuator, PLANT, RATE, q0=-0.1,
                                        lockstep=lockstep, **drive)
        self.drive.start()
        self.link = self.report = self.joint = None

    def up(self, timeout: float = 10.0):
        self.link, self.report = bring_up(self.host, self.profile, RATE, TAU_M_MAX, timeout=timeout)
        jb = JointBus(self.host, self.profile, silent_cycles=5)
        jb.on_other = self.link.dispatch
        # lockstep: each state is waited for (a loaded machine may take a while)
        self.joint = CanJoint(jb, RATE, TAU_M_MAX, float(SYSTEM.actuator.K_j[0]), lockstep_timeout=5.0)
        self.link.on_emcy = lambda code, text: self.joint.set_fault(f"EMCY 0x{code:04X}: {text}")
        return self.joint

    def cycle(self, tau: float):
        r = self.joint.read()
        if r is not None:
            self.joint.write(np.array([tau]))
        return r

    def handshake(self, what: str, cycles: int = 200):
        self.joint.start_handshake(what)
        for _ in range(cycles):
            self.cycle(0.0)
            if self.joint.handshake_result is not None:
                return self.joint.handshake_result
        return None

    def sdo(self, index: int, sub: int = 0) -> int:
        return self.drive._raw(index, sub)

    def seen(self) -> list[can.Message]:
        out = []
        while (m := self.monitor.recv(timeout=0.0)) is not None:
            out.append(m)
        return out

    def close(self) -> None:
        self.drive.stop()
        self.drive.local.nmt.stop_heartbeat()
        for b in (self.host, self.dev, self.monitor):
            b.shutdown()


@pytest.fixture
def bench():
    made = []

    def make(*a, **kw):
        b = Bench(*a, **kw)
        made.append(b)
        return b
    yield make
    for b in made:
        b.close()


def test_bring_up_writes_what_the_drive_then_holds(bench) -> None:
    b = bench()
    b.up()
    # independent truth: the drive's own object dictionary (what its SDO server stored)
    assert b.drive.local.nmt.state == "OPERATIONAL"
    assert b.sdo(0x6060) == 10 and b.drive.mode_display() == 10
    assert b.sdo(0x6072) == int(TAU_M_MAX / 0.1)          # per mille of the 100 Nm rated torque
    assert (b.sdo(0x60C2, 1), struct.unpack("<b", struct.pack("<B", b.sdo(0x60C2, 2) & 0xFF))[0]) == (1, -3)
    assert b.sdo(0x1006) == 1000 and b.sdo(0x1017) == 100
    # the drive builds its frames from the mapping it holds: the profile's layout, field for field
    drive = {f.can_id: f for f in b.drive.profile.frames}
    for fr in PROFILE.frames:
        if fr.trigger not in ("cycle", "sync"):
            continue
        d = drive[fr.can_id]
        assert d.dlc == fr.dlc and d.sender == fr.sender
        assert [(f.name, f.start, f.type) for f in d.fields] == [(f.name, f.start, f.type) for f in fr.fields]
        assert [f.scale for f in d.fields] == pytest.approx([f.scale for f in fr.fields], rel=1e-9)
    # the NMT and SDO services were used on the bus: reset communication, the boot-up, start
    ids = [(m.arbitration_id, bytes(m.data)) for m in b.seen()]
    assert (0x000, bytes([0x82, 1])) in ids and (0x701, b"\x00") in ids and (0x000, bytes([0x01, 1])) in ids
    assert sum(1 for i, _ in ids if i == 0x601) >= 20 and sum(1 for i, _ in ids if i == 0x581) >= 20
    assert b.report.checked_scales == ["tau_m", "tau_m_actual", "theta"]


def test_enabled_drive_runs_the_plant(bench) -> None:
    b = bench(PATIENT)
    j = b.up()
    assert b.handshake("enable") == ("enable", True, "enabled")
    assert b.drive.state == "OPERATION ENABLED" and j.enabled
    plant = FJRPlant(SYSTEM.actuator, PLANT)
    x = plant.rest_state(np.array([-0.1]))
    sub = plant.substeps_for(1 / RATE)
    b.cycle(0.0)
    prev = 0.0
    for k in range(200):
        tau = 20.0 * np.sin(k / 30.0)
        r = b.cycle(tau)
        assert r is not None
        for _ in range(sub):
            x = plant.rk4(x, np.array([prev]), np.zeros(1), 1 / RATE / sub)
        prev = round(tau / 0.1) * 0.1   # the target torque as 0x6071 carries it
        assert r.q[0] == pytest.approx(x[0, 0], abs=1.2e-7)
        assert r.theta[0] == pytest.approx(x[2, 0], abs=1.2e-7)
        assert r.tau_j[0] == pytest.approx(plant.tau_j(x)[0], abs=1e-4)
    assert abs(x[0, 0] + 0.1) > 1e-3 and not j.fault


def test_emcy_on_overcurrent_is_a_latched_fault_until_reset(bench) -> None:
    b = bench(PATIENT)
    j = b.up()
    assert b.handshake("enable")[1]
    b.cycle(30.0)
    b.cycle(30.0)   # the drive has taken the first command once it answers the next sync
    assert b.drive.tau_m_applied == pytest.approx(30.0)
    b.drive.faults.overcurrent = True
    for _ in range(5):
        b.cycle(30.0)
    assert j.fault.startswith("EMCY 0x2310"), j.fault
    assert b.drive.state == "FAULT" and b.drive.tau_m_applied == 0.0 and not j.enabled
    assert j.command_value(30.0) == 0.0 and b.link.emcy_count == 1
    b.drive.faults.overcurrent = False
    for _ in range(20):   # latched: the cause is gone, the fault stays until a reset
        b.cycle(30.0)
    assert j.fault.startswith("EMCY 0x2310") and b.drive.state == "FAULT"
    assert b.handshake("reset") == ("reset", True, "fault reset")
    assert b.drive.state == "SWITCH ON DISABLED" and not j.fault and not j.enabled
    assert b.handshake("enable") == ("enable", True, "enabled")
    b.cycle(5.0)
    b.cycle(5.0)
    assert b.drive.tau_m_applied == pytest.approx(5.0)


def test_enable_from_every_state_the_host_leaves_the_drive_in(bench) -> None:
    b = bench(PATIENT)
    b.up()
    assert b.handshake("enable")[1]
    assert b.handshake("disable") == ("disable", True, "disabled")
    assert b.drive.state == "READY TO SWITCH ON"
    assert b.handshake("enable") == ("enable", True, "enabled")       # from READY TO SWITCH ON
    assert b.handshake("reset")[1] and b.drive.state == "SWITCH ON DISABLED"
    assert b.handshake("reset")[1] and b.drive.state == "SWITCH ON DISABLED"   # bit 7 high twice: still a reset
    assert b.handshake("enable") == ("enable", True, "enabled")       # from SWITCH ON DISABLED
    b.drive.faults.fault = True
    b.cycle(0.0)
    b.cycle(0.0)
    b.drive.faults.fault = False
    assert b.drive.state == "FAULT"
    assert b.handshake("enable") == ("enable", True, "enabled")       # from FAULT, the fault gone
    assert b.drive.state == "OPERATION ENABLED"


def test_a_fault_that_stays_fails_the_enable(bench) -> None:
    b = bench(PATIENT)
    b.up()
    b.drive.faults.fault = True
    b.cycle(0.0)
    ok = b.handshake("enable", cycles=2000)
    assert ok is not None and not ok[1]
    assert "handshake step 2/5 timed out" in ok[2] and "statusword & 0x4F == 0x40" in ok[2]


def test_heartbeat_loss_is_a_fault(bench) -> None:
    b = bench(lockstep=False)
    j = b.up()
    assert b.handshake("enable")[1]
    b.drive.faults.heartbeat_loss = True
    t0 = time.monotonic()
    while not j.fault and time.monotonic() - t0 < 20.0:
        b.cycle(1.0)
        time.sleep(0.002)
    assert j.fault.startswith("no heartbeat for"), j.fault
    assert j.command_value(1.0) == 0.0 and not j.enabled


def test_nmt_reset_of_the_drive_is_a_fault(bench) -> None:
    b = bench(PATIENT)
    j = b.up()
    assert b.handshake("enable")[1]
    b.cycle(1.0)
    b.host.send(can.Message(arbitration_id=0, data=[0x81, 1], is_extended_id=False))   # reset node
    j.lockstep_timeout = 0.2    # a pre-operational drive answers no SYNC: each cycle waits this long
    for _ in range(10):
        b.cycle(1.0)
    # it sent its boot-up and answers no more PDOs: silent after silent_cycles
    assert j.fault.startswith("joint silent: no complete state for 5 cycles"), j.fault
    assert b.drive.local.nmt.state == "PRE-OPERATIONAL" and b.drive.tau_m_applied == 0.0


def test_drive_without_cst_is_refused(bench) -> None:
    b = bench(modes=(8, 9))
    with pytest.raises(Cia402Error, match=r"does not support cyclic synchronous torque \(mode 10\): supported "
                                          r"drive modes 0x6502 = 0x00000180"):
        b.up()


def test_drive_that_aborts_mode_10_is_refused(bench) -> None:
    class Claims(Cia402VirtualJoint):
        def _on_read(self, index, subindex, od):   # lists CST, refuses it when asked
            return 0x380 if index == 0x6502 else super()._on_read(index, subindex, od)

    b = bench()
    b.drive.stop()
    b.drive = Claims(b.dev, PROFILE, SYSTEM.actuator, PLANT, RATE, modes=(8, 9))
    b.drive.start()
    with pytest.raises(Cia402Error, match=r"writing 10 to 0x6060 \(mode of operation: cyclic synchronous "
                                          r"torque\): the drive aborted the SDO transfer with 0x06090030"):
        b.up()


def test_fixed_mapping_is_detected_at_bring_up(bench) -> None:
    b = bench(fixed_mapping=True)
    with pytest.raises(Cia402Error, match=r"RPDO1 \(frame rpdo1\) reads back as \[0x6040:00/16\], .* after "
                                          r"writing \[0x6040:00/16, 0x6071:00/16\]"):
        b.up()
    assert b.drive.local.nmt.state == "PRE-OPERATIONAL"   # never started


def test_scale_that_differs_from_the_drive_is_refused(bench, tmp_path) -> None:
    d = yaml.safe_load((CAN / "cia402_cst.yaml").read_text())
    d["canopen"]["eds"] = str(CAN / "eds" / "svea_virtual_cst.eds")
    d["frames"]["rpdo1"]["fields"]["tau_m"]["scale"] = 0.05     # as if the rated torque were 50 Nm
    b = bench(profile_from_dict(d, "half.yaml"), drive_profile=PROFILE)
    with pytest.raises(Cia402Error, match=r"field tau_m \(0x6071\) has scale 0.05 Nm, but the drive counts per "
                                          r"mille of its rated torque 0x6076 = 100000 mNm: 0.1 Nm"):
        b.up()


def test_no_drive_is_named(tmp_path) -> None:
    ch = f"cia402-{uuid.uuid4().hex}"
    host = can.Bus(interface="virtual", channel=ch)
    try:
        with pytest.raises(Cia402Error, match=r"no boot-up message from node 1 within 0.3 s"):
            bring_up(host, PROFILE, RATE, TAU_M_MAX, timeout=0.3)
    finally:
        host.shutdown()
