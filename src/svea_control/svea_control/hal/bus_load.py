"""How much of the bus one control cycle of a profile takes, on the wire.

Classic CAN frame lengths (ISO 11898-1), in bits, including the 3-bit interframe
space, with worst-case bit stuffing (Davis, Burns, Bril, Lukkien, "Controller Area
Network (CAN) schedulability analysis", Real-Time Systems 35, 2007, eq. (1)):

* 11-bit identifier: ``47 + 8 s + floor((34 + 8 s - 1) / 4)``,
* 29-bit identifier: ``67 + 8 s + floor((54 + 8 s - 1) / 4)``,

for a payload of ``s`` bytes.  One cycle carries the host's cyclic frames (sync,
command) and the device's state frames; the state is complete only once the sync and
every state frame are on the wire, which must happen within the receive window
(``rx_budget`` of the period).  A rate at which either does not fit cannot run on a
real bus, whatever the host's speed.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Sequence

from ..argtypes import parse_args, parser
from .profile import CanProfile, FrameSpec, ProfileError, load_profile


def frame_bits(dlc: int, extended: bool = False, *, stuffing: bool = True) -> int:
    """Bits on the wire of one classic CAN data frame, interframe space included."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN payload is 0..8 bytes, got {dlc}")
    base, stuffed = (67, 54) if extended else (47, 34)
    return base + 8 * dlc + ((stuffed + 8 * dlc - 1) // 4 if stuffing else 0)


def _bits(frames: tuple[FrameSpec, ...] | list[FrameSpec], stuffing: bool) -> int:
    return sum(frame_bits(f.dlc, f.extended, stuffing=stuffing) for f in frames)


@dataclass(frozen=True)
class BusLoad:
    """Per-cycle traffic of a profile at its bitrate (worst-case stuffing unless noted)."""

    profile: str
    bitrate: int
    cycle_bits: int          # every cyclic frame, both directions
    state_bits: int          # the sync plus the device's state frames
    cycle_bits_nominal: int  # without stuffing
    periodic_bits_per_s: float   # heartbeats and other periodic frames

    def utilization(self, rate_hz: float) -> float:
        """Fraction of the bus's time taken at ``rate_hz``."""
        return (self.cycle_bits * rate_hz + self.periodic_bits_per_s) / self.bitrate

    def state_time_s(self) -> float:
        """Time from the sync's start until the last state frame is on the wire."""
        return self.state_bits / self.bitrate

    def max_rate_hz(self, rx_budget: float = 1.0) -> float:
        """Highest rate at which the cycle fits the bus and the state the receive window."""
        by_load = (self.bitrate - self.periodic_bits_per_s) / self.cycle_bits
        by_window = rx_budget / self.state_time_s() if self.state_bits else by_load
        return min(by_load, by_window)

    def check(self, rate_hz: float, rx_budget: float) -> str:
        """'' when the cycle fits at ``rate_hz``; otherwise why not, with the numbers."""
        u = self.utilization(rate_hz)
        window = rx_budget / rate_hz
        if u <= 1.0 and self.state_time_s() <= window:
            return ""
        return (f"profile {self.profile} cannot run at {rate_hz:g} Hz on a {self.bitrate / 1e6:g} Mbit/s bus: "
                f"one cycle is {self.cycle_bits} bits (worst-case stuffing), {100 * u:.0f} % of the bus, and "
                f"the state needs {1e6 * self.state_time_s():.0f} us on the wire against a receive window of "
                f"{1e6 * window:.0f} us (rx_budget {rx_budget:g}); at most {self.max_rate_hz(rx_budget):.0f} Hz")


def bus_load(profile: CanProfile) -> BusLoad:
    """The per-cycle traffic of ``profile`` (see the module docstring)."""
    host = [f for f in profile.sent_by("host") if f.trigger == "cycle"]
    state = list(profile.cyclic_device_frames)
    sync = [profile.sync_frame] if profile.sync_frame is not None else []
    periodic = sum(frame_bits(f.dlc, f.extended) * 1000.0 / f.period_ms
                   for f in profile.frames if f.trigger == "periodic" and f.period_ms > 0)
    return BusLoad(profile.name, profile.bitrate, _bits(host + state, True), _bits(sync + state, True),
                   _bits(host + state, False), periodic)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m svea_control.hal.bus_load PROFILE --rate HZ``: the bus load of a cycle."""
    from ..core.config import ConfigError, resolve_config

    ap = parser("python -m svea_control.hal.bus_load",
                "Per-cycle CAN traffic of a profile (worst-case bit stuffing) and the highest rate it allows.",
                examples=("python -m svea_control.hal.bus_load dlr_bench --rate 3000",
                          "python -m svea_control.hal.bus_load config/can/cia402_cst.yaml --rate 1000 --rx-budget 0.5"),
                exit_codes="0 the profile fits the rate; 1 it does not; 2 bad input (unreadable profile, bad option)")
    ap.add_argument("profile", help="profile file, or a name under config/can (e.g. dlr_bench)")
    ap.add_argument("--rate", type=float, default=1000.0, help="cycle rate [Hz]")
    ap.add_argument("--rx-budget", type=float, default=0.6, help="fraction of the period for the state to arrive")
    a = parse_args(ap, argv)
    if not (a.rate > 0 and 0 < a.rx_budget <= 1):
        ap.error("--rate must be > 0 and --rx-budget in (0, 1]")
    try:
        b = bus_load(load_profile(resolve_config(a.profile, "can")))
    except (ConfigError, ProfileError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{b.profile}: {b.cycle_bits} bits per cycle ({b.cycle_bits_nominal} without stuffing), state "
          f"{1e6 * b.state_time_s():.0f} us on the wire; at {a.rate:g} Hz {100 * b.utilization(a.rate):.0f} % "
          f"of the {b.bitrate / 1e6:g} Mbit/s bus; at most {b.max_rate_hz(a.rx_budget):.0f} Hz "
          f"(rx_budget {a.rx_budget:g})")
    why = b.check(a.rate, a.rx_budget)
    if why:
        print(why)
    return 1 if why else 0


if __name__ == "__main__":
    raise SystemExit(main())
