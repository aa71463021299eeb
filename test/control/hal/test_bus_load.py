"""Per-cycle CAN traffic of a profile against the classic frame lengths worked out by
hand: an 8-byte frame with an 11-bit ID is 135 bits at worst (111 without stuffing),
with a 29-bit ID 160; an empty frame 55.  CAN FD frames against a bit-level encoder of
ISO 11898-1:2015 written here (dynamic stuffing from SOF to the payload's end, the
stuff count, the CRC field with its fixed stuff bits), and against frames counted by hand."""

from __future__ import annotations

import random

import pytest

from svea_control.core.config import config_dir
from svea_control.hal.bus_load import bus_load, fd_frame_bits, frame_bits, main
from svea_control.hal.profile import FD_LENGTHS, ProfileError, load_profile, profile_from_dict


def _bits(value: int, n: int) -> list[int]:
    return [(value >> (n - 1 - i)) & 1 for i in range(n)]


def encode_fd(can_id: int, data: bytes, extended: bool = False) -> tuple[list[int], int, int]:
    """A CAN FD data frame with the bit-rate switch as its transmitter sends it, SOF to the
    end of the interframe space; the index where the data phase starts (after BRS and the
    stuff bit that may follow it, as bus_load counts it); and the dynamic stuff bits."""
    if extended:   # SOF, base ID, SRR, IDE, extension, RRS, FDF, res, BRS
        head = [0] + _bits(can_id >> 18, 11) + [1, 1] + _bits(can_id & 0x3FFFF, 18) + [0, 1, 0, 1]
    else:          # SOF, ID, RRS, IDE, FDF, res, BRS
        head = [0] + _bits(can_id, 11) + [0, 0, 1, 0, 1]
    body = [0] + _bits(FD_LENGTHS.index(len(data)), 4) + [b for byte in data for b in _bits(byte, 8)]  # ESI, DLC
    out: list[int] = []
    run, last, n_stuff, switch = 0, -1, 0, 0
    for i, b in enumerate(head + body):
        if i == len(head):
            switch = len(out)
        out.append(b)
        run, last = (run + 1, b) if b == last else (1, b)
        if run == 5:                  # five equal bits: the complement follows
            out.append(1 - b)
            n_stuff += 1
            run, last = 1, 1 - b
    gray = (n_stuff % 8) ^ ((n_stuff % 8) >> 1)
    # stuff count (gray code, parity) and the CRC; the CRC's value does not change the
    # length (no dynamic stuffing in the CRC field), so its bits are left at zero
    field = _bits(gray, 3) + [bin(gray).count("1") % 2] + [0] * (17 if len(data) <= 16 else 21)
    for i, b in enumerate(field):   # a fixed stuff bit before the field and after every 4 bits
        if i % 4 == 0:
            out.append(1 - out[-1])
        out.append(b)
    out += [1, 1, 1] + [1] * 7 + [1] * 3   # CRC delimiter, ACK slot and delimiter, EOF, IFS
    return out, switch, n_stuff


def phases(frame: list[int], switch: int) -> tuple[int, int]:
    """(arbitration-rate bits, data-rate bits): the data phase runs to the CRC delimiter."""
    data = len(frame) - switch - 12
    return len(frame) - data, data


def test_frame_lengths_are_the_classic_figures() -> None:
    assert frame_bits(8) == 135 and frame_bits(8, stuffing=False) == 111
    assert frame_bits(8, extended=True) == 160
    assert frame_bits(0) == 55 and frame_bits(5) == 105
    with pytest.raises(ValueError, match="0..8 bytes"):
        frame_bits(9)


def test_dlr_bench_fits_1_khz_but_not_3_khz_on_1_mbit() -> None:
    b = bus_load(load_profile(config_dir() / "can" / "dlr_bench.yaml"))
    # sync (0 bytes) + command (5) + three 8-byte state frames; the state: sync + the three
    assert b.cycle_bits == 55 + 105 + 3 * 135 and b.state_bits == 55 + 3 * 135
    assert b.periodic_load == pytest.approx(65 * 10 / 1e6)          # a 1-byte heartbeat every 100 ms
    assert not b.fd and b.cycle_s == pytest.approx(565e-6)
    assert b.utilization(1000.0) == pytest.approx((565 * 1000 + 650) / 1e6)
    assert b.check(1000.0, 0.6) == ""
    why = b.check(3000.0, 0.6)
    assert "cannot run at 3000 Hz" in why and "460 us" in why and "200 us" in why
    assert b.max_rate_hz(0.6) == pytest.approx(0.6 / 460e-6)       # the receive window binds first
    assert b.max_rate_hz(1.0) == pytest.approx((1e6 - 650) / 565)   # then the bus itself


def test_the_command_line_says_whether_the_rate_fits(capsys) -> None:
    assert main(["dlr_bench", "--rate", "1000"]) == 0
    assert "at most 1304 Hz" in capsys.readouterr().out
    assert main(["dlr_bench", "--rate", "3000"]) == 1
    assert main(["no_such_profile"]) == 2
    assert "no such config file" in capsys.readouterr().err


def test_fd_frames_counted_by_hand() -> None:
    # 8 bytes, 11-bit ID: 17 head bits + 4 stuff + 12 tail at the arbitration rate; ESI + DLC
    # + 64 = 69, 17 stuff (21 in the 86 bits up to the payload's end, less the head's 4),
    # stuff count + CRC17 = 21 with 6 fixed stuff bits, the CRC delimiter: 114 at the data rate
    assert fd_frame_bits(8) == (33, 114)
    assert fd_frame_bits(8, stuffing=False) == (29, 97)
    # 24 bytes: CRC21, 25 bits with 7 fixed stuff bits; 53 - 4 = 49 dynamic ones in the body
    assert fd_frame_bits(24) == (33, 197 + 49 + 32 + 1)
    # 29-bit ID: 36 head bits, 8 of their stuff bits
    assert fd_frame_bits(8, extended=True)[0] == 36 + 8 + 12
    # without the bit-rate switch every bit is at the arbitration rate
    assert fd_frame_bits(8, brs=False) == (33 + 114, 0)
    # the command and the state of dlr_bench_fd at 1 / 5 Mbit/s: about 146 us per cycle
    t = sum(a * 1e-6 + d * 0.2e-6 for a, d in (fd_frame_bits(8), fd_frame_bits(24)))
    assert t == pytest.approx(144.6e-6)
    for bad in (9, 13, 65):
        with pytest.raises(ValueError, match="12, 16, 20, 24, 32, 48, 64"):
            fd_frame_bits(bad)


@pytest.mark.parametrize("extended", [False, True])
def test_fd_frame_bits_bound_every_frame_and_count_its_fixed_part(extended: bool) -> None:
    rng = random.Random(7)
    for size in FD_LENGTHS:
        worst = fd_frame_bits(size, extended)
        nominal = fd_frame_bits(size, extended, stuffing=False)
        payloads = [bytes(size), bytes([0xFF] * size), bytes([0x0F] * size)] + \
            [bytes(rng.randrange(256) for _ in range(size)) for _ in range(40)]
        for data in payloads:
            can_id = rng.randrange(1 << (29 if extended else 11))
            frame, switch, n_stuff = encode_fd(can_id, data, extended)
            a, d = phases(frame, switch)
            assert a <= worst[0] and d <= worst[1], (size, data.hex(), (a, d), worst)
            assert len(frame) - n_stuff == sum(nominal), (size, data.hex())
        # the bound is reached but for the few bits that the head's fixed bits (RRS, IDE, FDF,
        # res, BRS) keep from stuffing: a payload of alternating runs of four 0s and four 1s,
        # in the right phase, takes a stuff bit after every fourth bit, whatever its length
        pattern = "00001111" * (size + 1)
        longest = max(len(encode_fd(can_id, bytes(int(pattern[r + i:r + i + 8], 2) for i in range(0, 8 * size, 8)),
                                    extended)[0])
                      for r in range(8) for can_id in (0, 1, 0x3F, 0x555, (1 << (29 if extended else 11)) - 1))
        assert 0 <= sum(worst) - longest <= 4, (size, sum(worst), longest)


def fd_profile(**over) -> dict:
    frames = {
        "cmd": {"id": 0x101, "sender": "host", "trigger": "cycle", "dlc": 8, "fd": True,
                "fields": {"tau_m": {"start": 0, "type": "int32"}}},
        "state": {"id": 0x181, "sender": "device", "trigger": "sync", "dlc": 24, "fd": True,
                  "fields": {"q": {"start": 0, "type": "int32"}, "theta": {"start": 4, "type": "int32"},
                             "tau_j": {"start": 20, "type": "int32"}}},
    }
    for name, changes in over.pop("frames", {}).items():
        frames[name] = {**frames[name], **changes}
    return {"name": "fd_test", "bitrate": 1_000_000, "data_bitrate": 5_000_000,
            "handshake": {"enable": []}, "frames": frames, **over}


def test_fd_profiles_validate_lengths_and_the_data_bit_rate() -> None:
    p = profile_from_dict(fd_profile())
    assert p.fd and p.data_bitrate == 5_000_000 and p.frame("state").brs
    assert p.frame("state").field("tau_j").start == 20
    b = bus_load(p)
    assert b.fd and b.cycle_s == pytest.approx(144.6e-6)
    with pytest.raises(ProfileError, match=r"frame state\.dlc: CAN FD frames carry .*, got 25"):
        profile_from_dict(fd_profile(frames={"state": {"dlc": 25}}))
    with pytest.raises(ProfileError, match=r"classic CAN frames carry 0\.\.8 bytes, got 24 \(more needs fd: true\)"):
        profile_from_dict(fd_profile(frames={"state": {"fd": False}}))
    with pytest.raises(ProfileError, match="bit-rate switch .* is for CAN FD frames"):
        profile_from_dict(fd_profile(frames={"state": {"fd": False, "dlc": 8, "brs": True,
                                                       "fields": {"q": {"start": 0, "type": "int32"},
                                                                  "theta": {"start": 4, "type": "int32"}}}}))
    bad = fd_profile()
    del bad["data_bitrate"]
    with pytest.raises(ProfileError, match="data_bitrate: CAN FD frames with the bit-rate switch need"):
        profile_from_dict(bad)
    with pytest.raises(ProfileError, match=r"field tau_j.*bytes 22\.\.25 run past the frame's DLC 24"):
        profile_from_dict(fd_profile(frames={"state": {"fields": {"q": {"start": 0, "type": "int32"},
                                                                  "theta": {"start": 4, "type": "int32"},
                                                                  "tau_j": {"start": 22, "type": "int32"}}}}))
    # without the bit-rate switch an FD profile needs no data bit rate: one rate throughout
    nobrs = fd_profile(frames={"cmd": {"brs": False}, "state": {"brs": False}})
    del nobrs["data_bitrate"]
    b = bus_load(profile_from_dict(nobrs))
    assert b.cycle_s == pytest.approx((147 + 33 + 279) * 1e-6)


def test_dlr_bench_fd_carries_the_papers_3_khz(capsys) -> None:
    p = load_profile(config_dir() / "can" / "dlr_bench_fd.yaml")
    assert p.command_is_sync and p.sync_frame is p.frame("motor_torque_cmd")
    b = bus_load(p)
    # the command (8 bytes), which is the sync, and the 24-byte state: 55.8 + 88.8 us, both
    # in the receive window
    assert b.cycle_s == pytest.approx(144.6e-6) and b.state_time_s() == pytest.approx(144.6e-6)
    assert b.check(3000.0, 0.6) == "" and b.utilization(3000.0) == pytest.approx(0.4338 + 650 / 1e6, abs=1e-4)
    assert main(["dlr_bench_fd", "--rate", "3000"]) == 0
    out = capsys.readouterr().out
    assert "43 % of the CAN FD bus (1 Mbit/s arbitration, 5 Mbit/s data)" in out and "at most 4149 Hz" in out


def test_only_the_command_can_double_as_the_sync() -> None:
    with pytest.raises(ProfileError, match=r"frame state\.sync: only a host frame sent every cycle"):
        profile_from_dict(fd_profile(frames={"state": {"sync": True}}))
    two = fd_profile(frames={"cmd": {"sync": True}})
    two["frames"]["sync"] = {"id": 0x80, "sender": "host", "trigger": "cycle", "dlc": 0}
    with pytest.raises(ProfileError, match="one sync per cycle, got cmd, sync"):
        profile_from_dict(two)
    other = fd_profile()
    other["frames"]["aux"] = {"id": 0x102, "sender": "host", "trigger": "cycle", "dlc": 1, "sync": True,
                              "fields": {"mode": {"start": 0, "type": "uint8"}}}
    with pytest.raises(ProfileError, match="frame aux.sync: the frame that doubles as the sync must be the command"):
        profile_from_dict(other)
    assert profile_from_dict(fd_profile(frames={"cmd": {"sync": True}})).command_is_sync
    assert not profile_from_dict(fd_profile()).command_is_sync


def test_n_joints_share_a_broadcast_sync_and_send_the_rest_each() -> None:
    """Hand-counted from the one-joint figures above: dlr_bench's field-less sync (55 bits)
    goes once, the 105-bit command, the three 135-bit states and the heartbeat per joint;
    dlr_bench_fd's command is each joint's sync, so each joint sends its whole cycle."""
    classic = load_profile(config_dir() / "can" / "dlr_bench.yaml")
    b2 = bus_load(classic, joints=2)
    assert b2.cycle_bits == 55 + 2 * (105 + 3 * 135) and b2.state_bits == 55 + 2 * 3 * 135
    assert b2.periodic_load == pytest.approx(2 * 65 * 10 / 1e6)
    assert "with 2 joints cannot run at 1000 Hz" in b2.check(1000.0, 0.6)   # 108 % of the bus
    fd = load_profile(config_dir() / "can" / "dlr_bench_fd.yaml")
    one, seven = bus_load(fd), bus_load(fd, joints=7)
    assert seven.cycle_bits == 7 * one.cycle_bits and seven.state_bits == 7 * one.state_bits
    assert seven.cycle_s == pytest.approx(7 * one.cycle_s)
    # 7 joints of the bench's FD profile take 1012 us a cycle: not at 1 kHz, 3 joints do
    assert "cannot run at 1000 Hz" in seven.check(1000.0, 0.6)
    assert bus_load(fd, joints=3).check(1000.0, 0.6) == ""
    with pytest.raises(ValueError, match="joints"):
        bus_load(fd, joints=0)


def test_the_command_line_counts_joints(capsys) -> None:
    assert main(["dlr_bench_fd", "--rate", "1000", "--joints", "3"]) == 0
    assert "dlr_bench_fd, 3 joints: 1377 bits per cycle" in capsys.readouterr().out
    assert main(["dlr_bench_fd", "--rate", "1000", "--joints", "7"]) == 1
    assert "with 7 joints cannot run at 1000 Hz" in capsys.readouterr().out
