"""CanArm, N joints on one bus behind the cycle's joint interface, against the virtual arm
(one plant of the planar two-link arm, the device side of each joint at its node) on
python-can's virtual bus.  Each cycle waits for every joint's state (lockstep waits, no
deadline within the period), so the exchange does not depend on the machine's load."""

from __future__ import annotations

import itertools
import time

import can
import numpy as np
import pytest

from svea_control.core.config import config_dir, load_system, resolve_config
from svea_control.hal.arm_bus import ArmBus
from svea_control.hal.can_arm import CanArm
from svea_control.hal.codec import decode
from svea_control.hal.profile import load_profile
from svea_sim.plant import PlantParams
from svea_sim.virtual_arm import VirtualArm
from svea_sim.virtual_joint import FaultInjection

SYSTEM = load_system(resolve_config("planar2_svea", "systems"))
NAMES = tuple(SYSTEM.joint_names)
RATE = 500.0
_channels = itertools.count()


class Rig:
    """The host's arm and the virtual arm on one virtual bus; ``fault_joints``: the joints
    :attr:`faults` applies to."""

    def __init__(self, profile: str, nodes: tuple[int, ...], fault_joints: list[str] | None = None) -> None:
        base = load_profile(config_dir() / "can" / f"{profile}.yaml")
        self.profiles = [base.for_node(n) for n in nodes]
        ch = f"arm-test-{next(_channels)}"
        self.host_bus = can.Bus(interface="virtual", channel=ch)
        self.dev_bus = can.Bus(interface="virtual", channel=ch)
        self.faults = FaultInjection()
        self.device = VirtualArm(self.dev_bus, self.profiles, NAMES, SYSTEM.actuator, PlantParams.from_system(SYSTEM),
                                 RATE, faults=self.faults, fault_joints=fault_joints)
        self.arm = CanArm(ArmBus(self.host_bus, self.profiles, NAMES), NAMES, RATE, SYSTEM.actuator.tau_m_max,
                          SYSTEM.actuator.K_j, silent_cycles=3, lockstep_timeout=0.5)
        self.reasons: list[str] = []
        self.arm.on_fault = self.reasons.append
        self.device.start()

    def cycle(self, tau_m) -> object:
        self.arm.prepare(None, None)
        r = self.arm.read()
        if r is not None and tau_m is not None:
            self.arm.write(np.asarray(tau_m, dtype=float))
        return r

    def enable(self) -> tuple:
        self.arm.start_handshake("enable")
        t_end = time.monotonic() + 10.0           # a step's timeout is 200 ms of wall time
        while time.monotonic() < t_end:
            self.cycle(None)
            if self.arm.handshake_result is not None:
                return self.arm.handshake_result
        raise AssertionError("the enable handshake did not end")

    def close(self) -> None:
        self.device.stop()
        self.arm.arm_bus.shutdown()
        self.dev_bus.shutdown()


@pytest.fixture(params=[("dlr_arm", (1, 2)), ("dlr_arm_fd", (1, 2)), ("dlr_arm", (3, 9))],
                ids=["classic", "fd_shared_command", "classic_nodes_3_9"])
def rig(request):
    r = Rig(*request.param)
    yield r
    r.close()


def test_each_joint_gets_its_own_torque_and_reports_its_own_state(rig):
    assert rig.cycle(None) is not None and rig.arm.seen
    assert rig.enable() == ("enable", True, "enabled")
    assert rig.arm.enabled and all(j.enabled for j in rig.device.joints)
    tau = np.array([3.25, -1.5])
    for _ in range(20):
        r = rig.cycle(tau)
    # the device applies each joint's command (0.1 mNm steps on the wire)
    np.testing.assert_allclose(rig.device.tau_m_applied, tau, atol=1e-4)
    # each joint's reading is the state that joint's device sent, to the frame's resolution
    # (0.1 arcsec, 1e-6 rad/s, 0.1 mNm)
    sent: dict[int, dict] = {}
    for j in rig.device.joints:
        own = j.sensor_values
        j.sensor_values = lambda own=own, i=j.index: sent.setdefault(i, {}).update(own()) or sent[i]
    r = rig.cycle(tau)
    for i in range(2):
        assert r.q[i] == pytest.approx(sent[i]["q"], abs=5e-7)
        assert r.qdot[i] == pytest.approx(sent[i]["qdot"], abs=1e-6)
        assert r.theta[i] == pytest.approx(sent[i]["theta"], abs=5e-7)
        assert r.tau_j[i] == pytest.approx(sent[i]["tau_j"], abs=1e-4)
    x = rig.device.x
    assert r.q.shape == (2,) and r.tau_m.shape == (2,)
    np.testing.assert_allclose(r.tau_m, tau, atol=1e-4)     # applied over the period this state ends
    assert abs(x[2, 0] - x[2, 1]) > 1e-6                     # the joints moved differently
    assert rig.arm.fault == "" and rig.arm.counts["no_state"] == 0


def test_the_shared_command_is_one_frame_with_every_joint_at_its_slot():
    rig = Rig("dlr_arm_fd", (1, 2))
    try:
        seen: list[can.Message] = []
        handle = rig.device.handle
        rig.device.handle = lambda m: (seen.append(m), handle(m))   # noqa: E731 - the device's inbox, recorded
        assert rig.enable()[1]
        seen.clear()
        for _ in range(3):
            rig.cycle([2.0, -0.75])
        cmds = [m for m in seen if m.arbitration_id == 0x100]
        assert len(cmds) == 3 and all(m.is_fd and len(m.data) == 32 for m in cmds)
        for p, want in zip(rig.profiles, (2.0, -0.75)):
            assert decode(p.frame("motor_torque_cmd"), bytes(cmds[-1].data))["tau_m"] == pytest.approx(want, abs=1e-4)
        assert not [m for m in seen if m.arbitration_id in (0x101, 0x102)]
    finally:
        rig.close()


@pytest.mark.parametrize("profile", ["dlr_arm", "dlr_arm_fd"])
def test_one_silent_joint_stops_the_whole_arm_and_is_named(profile):
    rig = Rig(profile, (1, 2), fault_joints=["joint_b"])
    try:
        assert rig.enable()[1]
        for _ in range(5):
            rig.cycle([4.0, 2.0])
        rig.faults.silent = True                       # joint_b only: joint_a goes on answering
        for _ in range(6):
            assert rig.cycle([4.0, 2.0]) is None       # no cycle without every joint's state
            if rig.arm.fault:
                break
        # silent: no complete state for 3 cycles, or (each wait is long here) no heartbeat
        assert rig.arm.fault.startswith("joint_b: joint silent: no "), rig.arm.fault
        assert rig.reasons[0] == rig.arm.fault
        assert rig.arm.joints[0].fault == "stopped with the arm: joint_b faulted"
        assert not rig.arm.enabled
        # zero torque reaches every motor: joint_a's device was disabled by the handshake,
        # and the periods since ran on zero
        for _ in range(2):
            rig.cycle([4.0, 2.0])
        assert not rig.device.joints[0].enabled and rig.device.tau_m_applied[0] == 0.0
        # the joint answers again: the arm re-enables
        rig.faults.silent = False
        assert rig.enable() == ("enable", True, "enabled")
        assert rig.cycle([1.0, 1.0]) is not None and rig.arm.fault == ""
    finally:
        rig.close()


def test_a_device_fault_on_one_joint_latches_every_joint():
    rig = Rig("dlr_arm", (1, 2), fault_joints=["joint_a"])
    try:
        assert rig.enable()[1]
        rig.cycle([1.0, 1.0])
        with rig.device.lock:
            rig.faults.fault = True
        for _ in range(3):
            rig.cycle([1.0, 1.0])
        assert rig.arm.fault.startswith("joint_a: device fault: joint fault word"), rig.arm.fault
        assert all(j.fault for j in rig.arm.joints) and not rig.arm.enabled
        # enabling fails while the device still indicates it, and says which joint
        what, ok, msg = rig.enable()
        assert not ok and msg.startswith("joint_a: ") and "joint_b" not in msg
    finally:
        rig.close()


def test_bus_off_stops_the_arm_and_is_the_bus_s_not_a_joint_s():
    rig = Rig("dlr_arm_fd", (1, 2), fault_joints=["joint_b"])
    try:
        assert rig.enable()[1]
        rig.cycle([1.0, 1.0])
        rig.faults.error_frame = "bus_off"            # one error frame, seen by every joint's exchange
        for _ in range(3):
            rig.cycle([1.0, 1.0])
            if rig.arm.fault:
                break
        assert rig.arm.fault == "the bus: bus-off", rig.arm.fault
        assert all(j.fault for j in rig.arm.joints) and not rig.arm.enabled
        rig.cycle([1.0, 1.0])                         # every joint's exchange has taken it by now
        assert [jb.counts.bus_off for jb in rig.arm.buses] == [1, 1]
    finally:
        rig.close()


def test_an_arm_is_refused_where_its_frames_cannot_share_the_bus():
    bench = load_profile(config_dir() / "can" / "dlr_bench.yaml")
    bus = can.Bus(interface="virtual", channel="arm-refused")
    try:
        with pytest.raises(ValueError, match="joint_b \\(node 2\\): frame motor_state has ID 0x182"):
            ArmBus(bus, [bench.for_node(1), bench.for_node(2)], NAMES)
        with pytest.raises(ValueError, match="fault_joints: no joint joint_c"):
            VirtualArm(bus, [bench.for_node(1), bench.for_node(4)], NAMES, SYSTEM.actuator,
                       PlantParams.from_system(SYSTEM), RATE, fault_joints=["joint_c"])
    finally:
        bus.shutdown()
