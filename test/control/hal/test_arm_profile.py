"""Several joints on one bus, as data: a profile moved to another node ID (CANopen's
function code + node ID), a shared frame's per-joint fields at the node's slot, frames of
two joints that collide, and the bus arithmetic of an arm counted by hand."""

from __future__ import annotations

import pytest

from svea_control.core.config import config_dir
from svea_control.hal.bus_load import arm_bus_load, bus_load, main
from svea_control.hal.profile import ProfileError, check_bus, load_profile, profile_from_dict

CAN = config_dir() / "can"
ARM_FD = load_profile(CAN / "dlr_arm_fd.yaml")
ARM = load_profile(CAN / "dlr_arm.yaml")
BENCH = load_profile(CAN / "dlr_bench.yaml")


def test_a_node_moves_its_own_frames_and_keeps_the_shared_ones():
    p = ARM.for_node(5)
    ids = {f.name: f.can_id for f in p.frames}
    assert ids == {"sync": 0x080, "motor_torque_cmd": 0x105, "control": 0x115, "motor_state": 0x185,
                   "link_state": 0x285, "joint_torque": 0x385, "heartbeat": 0x705}
    assert p.node_id == 5 and ARM.for_node(1) is ARM
    assert p.frame("sync").shared and not p.frame("motor_torque_cmd").shared


def test_a_shared_command_carries_each_node_at_its_slot():
    for node in range(1, 8):
        f = ARM_FD.for_node(node).frame("motor_torque_cmd")
        assert f.can_id == 0x100 and f.field("tau_m").start == 4 * (node - 1)
        assert f.field("counter").start == 28            # common to all joints
    assert ARM_FD.for_node(3).frame("state").can_id == 0x183
    with pytest.raises(ProfileError, match=r"node 8: frame motor_torque_cmd, field counter: byte 28 overlaps field "
                                           r"tau_m; the frame has room for nodes 1\.\.7"):
        ARM_FD.for_node(8)


def test_frames_of_two_joints_that_collide_are_refused_naming_both():
    check_bus([ARM.for_node(n) for n in range(1, 8)], [f"joint{n}" for n in range(1, 8)])
    check_bus([ARM_FD.for_node(n) for n in range(1, 8)], [f"joint{n}" for n in range(1, 8)])
    # dlr_bench's three state frames take consecutive IDs: node 2's first is node 1's second
    with pytest.raises(ProfileError, match=r"joint2 \(node 2\): frame motor_state has ID 0x182, which is joint1's "
                                           r"frame link_state"):
        check_bus([BENCH.for_node(1), BENCH.for_node(2)], ["joint1", "joint2"])
    check_bus([BENCH.for_node(1), BENCH.for_node(4)], ["joint1", "joint2"])   # spaced IDs do not collide
    with pytest.raises(ProfileError, match="one bus runs at one bit rate"):
        check_bus([ARM, ARM_FD.for_node(2)], ["a", "b"])


def test_profile_keys_for_arms_are_validated():
    base = {"name": "p", "frames": {
        "cmd": {"id": 0x100, "sender": "host", "dlc": 8, "shared": True, "sync": True,
                "fields": {"tau_m": {"start": 0, "type": "int16", "stride": 2}}},
        "st": {"id": 0x181, "sender": "device", "dlc": 8, "fields": {
            "q": {"start": 0, "type": "int16"}, "theta": {"start": 2, "type": "int16"},
            "tau_j": {"start": 4, "type": "int16"}}}},
        "handshake": {"enable": []}}
    p = profile_from_dict(base)
    assert p.for_node(4).frame("cmd").field("tau_m").start == 6
    with pytest.raises(ProfileError, match="node 5: frame cmd, field tau_m: bytes 8..9 run past the DLC 8"):
        p.for_node(5)
    bad = {**base, "frames": {**base["frames"], "st": {**base["frames"]["st"], "shared": True}}}
    with pytest.raises(ProfileError, match="frame st.shared: only a host frame can be shared"):
        profile_from_dict(bad)
    f = base["frames"]["cmd"]
    with pytest.raises(ProfileError, match="per-joint fields \\(stride\\) belong in a shared frame"):
        profile_from_dict({**base, "frames": {**base["frames"], "cmd": {**f, "shared": False}}})
    with pytest.raises(ProfileError, match="stride: the next joint's field would overlap this one"):
        profile_from_dict({**base, "frames": {**base["frames"], "cmd": {**f, "fields": {
            "tau_m": {"start": 0, "type": "int16", "stride": 1}}}}})
    with pytest.raises(ProfileError, match=r"node_id: must be in \[1, 127\]"):
        profile_from_dict({**base, "node_id": 0})
    with pytest.raises(ProfileError, match="a CANopen profile takes its node ID from canopen.node_id"):
        load_profile(CAN / "cia402_cst.yaml").for_node(2)


def test_seven_joints_at_1khz_fit_on_fd_with_a_shared_command_only():
    # dlr_arm_fd, counted by hand (11-bit IDs, bit-rate switch, worst-case stuffing):
    # the 32-byte command: 17 + 4 stuff + 12 bits at 1 Mbit/s; ESI + DLC + payload 261,
    # stuff (17 + 261 - 1) // 4 - 4 = 65, CRC21 field 25, fixed stuff 7, delimiter 1: 359 bits
    # at 5 Mbit/s.  Each 24-byte state: 33 bits, and 197 + 49 + 25 + 7 + 1 = 279 bits.
    b = bus_load(ARM_FD, 7)
    assert b.cycle_bits == (33 + 359) + 7 * (33 + 279)
    assert b.state_s == pytest.approx((33 + 7 * 33) * 1e-6 + (359 + 7 * 279) / 5e6)
    assert b.check(1000.0, 0.8) == ""
    assert "receive window of 600 us" in b.check(1000.0, 0.6)
    # each joint's own command (dlr_bench_fd) does not fit, nor does classic CAN
    assert "102 % of the bus" in bus_load(load_profile(CAN / "dlr_bench_fd.yaml"), 7).check(1000.0, 0.8)
    assert bus_load(ARM, 7).check(1000.0, 0.8)
    assert bus_load(ARM, 2).check(500.0, 0.6) == ""
    # the broadcast sync of dlr_arm goes once, everything else once per joint
    one, two = bus_load(ARM, 1), bus_load(ARM, 2)
    assert two.cycle_bits - one.cycle_bits == one.cycle_bits - 55
    with pytest.raises(ValueError, match="shared frame motor_torque_cmd carries 7 joints, not 8"):
        bus_load(ARM_FD, 8)


def test_an_arm_of_two_joint_types_counts_each_shared_frame_once():
    wrist = profile_from_dict({**__import__("yaml").safe_load((CAN / "dlr_arm.yaml").read_text()),
                               "name": "dlr_arm_wrist"}).for_node(2)
    mixed = arm_bus_load([ARM, wrist])
    assert mixed.profile == "dlr_arm + dlr_arm_wrist" and mixed.joints == 2
    assert mixed.cycle_bits == bus_load(ARM, 2).cycle_bits      # one sync, each joint's own frames
    assert mixed.state_s == pytest.approx(bus_load(ARM, 2).state_s)


def test_the_tool_says_so(capsys):
    assert main([str(CAN / "dlr_arm_fd.yaml"), "--rate", "1000", "--joints", "7", "--rx-budget", "0.8"]) == 0
    assert main([str(CAN / "dlr_bench_fd.yaml"), "--rate", "1000", "--joints", "7", "--rx-budget", "0.8"]) == 1
    assert main([str(CAN / "dlr_arm_fd.yaml"), "--joints", "8"]) == 2
    assert "carries 7 joints" in capsys.readouterr().err
