"""Per-cycle CAN traffic of a profile against the classic frame lengths worked out by
hand: an 8-byte frame with an 11-bit ID is 135 bits at worst (111 without stuffing),
with a 29-bit ID 160; an empty frame 55."""

from __future__ import annotations

import pytest

from svea_control.core.config import config_dir
from svea_control.hal.bus_load import bus_load, frame_bits, main
from svea_control.hal.profile import load_profile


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
    assert b.periodic_bits_per_s == pytest.approx(65 * 10)          # a 1-byte heartbeat every 100 ms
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
