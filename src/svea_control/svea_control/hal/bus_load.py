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

CAN FD frames (ISO 11898-1:2015) are counted bit by bit, in two phases:

* at the arbitration rate: SOF, the identifier, RRS, IDE, FDF, res and BRS (17 bits with
  an 11-bit identifier, 36 with a 29-bit one, SRR included), their dynamic stuff bits,
  and after the CRC delimiter ACK slot, ACK delimiter, EOF and the interframe space (12);
* at the data rate (with the bit-rate switch): ESI, DLC, the payload, their dynamic stuff
  bits, the CRC field (the 4-bit stuff count, CRC17 for payloads up to 16 bytes, CRC21
  above, and its fixed stuff bits: one before the stuff count, then one after every 4
  bits, 6 with CRC17, 7 with CRC21) and the CRC delimiter.

Dynamic stuffing runs from SOF to the end of the payload only; at worst it inserts
``floor((L - 1) / 4)`` bits into a run of L bits, of which ``floor((A - 1) / 4)`` fall into
the A bits before the switch (counted at the arbitration rate: an upper bound, as the one
after BRS is sent at the data rate).  A frame without the bit-rate switch sends every bit
at the arbitration rate.

``joints``: N joints of the profile's kind on one bus, each at its own node ID.  A shared
frame (a field-less sync, a broadcast command with every joint's torque) goes once; every
other cyclic frame, and the periodic ones (heartbeats), once per joint.  The state is
complete once every joint's state frames are on the wire.  A command of each joint's own
that doubles as the sync goes once per joint, so each joint's sync precedes the states (the
whole cycle is the state window).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Sequence

from ..argtypes import parse_args, parser
from .profile import FD_LENGTHS, CanProfile, FrameSpec, ProfileError, load_profile, slots


def frame_bits(dlc: int, extended: bool = False, *, stuffing: bool = True) -> int:
    """Bits on the wire of one classic CAN data frame, interframe space included."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN payload is 0..8 bytes, got {dlc}")
    base, stuffed = (67, 54) if extended else (47, 34)
    return base + 8 * dlc + ((stuffed + 8 * dlc - 1) // 4 if stuffing else 0)


def fd_frame_bits(size: int, extended: bool = False, *, brs: bool = True, stuffing: bool = True) -> tuple[int, int]:
    """(bits at the arbitration rate, bits at the data rate) of one CAN FD data frame of
    ``size`` payload bytes, interframe space included (see the module docstring); without
    the bit-rate switch (``brs``) every bit is at the arbitration rate."""
    if size not in FD_LENGTHS:
        raise ValueError(f"a CAN FD payload is one of {', '.join(map(str, FD_LENGTHS))} bytes, got {size}")
    head = 36 if extended else 17                   # SOF .. BRS
    body = 5 + 8 * size                             # ESI, DLC, payload
    crc_field = 4 + (17 if size <= 16 else 21)      # stuff count (gray code + parity), CRC
    fixed_stuff = 1 + (crc_field - 1) // 4
    tail = 1 + 1 + 7 + 3                            # ACK slot, ACK delimiter, EOF, interframe space
    stuff_head = (head - 1) // 4 if stuffing else 0
    stuff_body = ((head + body - 1) // 4 - stuff_head) if stuffing else 0
    arb = head + stuff_head + tail
    data = body + stuff_body + crc_field + fixed_stuff + 1   # + CRC delimiter
    return (arb, data) if brs else (arb + data, 0)


def frame_phase_bits(f: FrameSpec, stuffing: bool = True) -> tuple[int, int]:
    """(arbitration-rate bits, data-rate bits) of a profile's frame, classic or FD."""
    if f.fd:
        return fd_frame_bits(f.dlc, f.extended, brs=f.brs, stuffing=stuffing)
    return frame_bits(f.dlc, f.extended, stuffing=stuffing), 0


def frame_time_s(f: FrameSpec, bitrate: int, data_bitrate: int, stuffing: bool = True) -> float:
    """Time one frame takes on the wire."""
    a, d = frame_phase_bits(f, stuffing)
    return a / bitrate + d / data_bitrate


@dataclass(frozen=True)
class BusLoad:
    """Per-cycle traffic of a profile at its bit rates (worst-case stuffing unless noted).

    Bits are counted at both rates together; the times weigh each phase by its rate."""

    profile: str
    joints: int
    bitrate: int
    data_bitrate: int        # the bitrate of a classic bus
    fd: bool                 # any frame is CAN FD
    cycle_bits: int          # every cyclic frame, both directions
    state_bits: int          # the sync plus the device's state frames
    cycle_bits_nominal: int  # without stuffing
    cycle_s: float           # every cyclic frame on the wire
    state_s: float           # from the sync's start to the last state frame's end
    periodic_load: float     # fraction of the bus taken by heartbeats and other periodic frames

    def utilization(self, rate_hz: float) -> float:
        """Fraction of the bus's time taken at ``rate_hz``."""
        return self.cycle_s * rate_hz + self.periodic_load

    def state_time_s(self) -> float:
        """Time from the sync's start until the last state frame is on the wire."""
        return self.state_s

    def max_rate_hz(self, rx_budget: float = 1.0) -> float:
        """Highest rate at which the cycle fits the bus and the state the receive window."""
        by_load = (1.0 - self.periodic_load) / self.cycle_s
        by_window = rx_budget / self.state_s if self.state_s else by_load
        return min(by_load, by_window)

    def bus_name(self) -> str:
        if not self.fd:
            return f"{self.bitrate / 1e6:g} Mbit/s bus"
        return f"CAN FD bus ({self.bitrate / 1e6:g} Mbit/s arbitration, {self.data_bitrate / 1e6:g} Mbit/s data)"

    def check(self, rate_hz: float, rx_budget: float) -> str:
        """'' when the cycle fits at ``rate_hz``; otherwise why not, with the numbers."""
        u = self.utilization(rate_hz)
        window = rx_budget / rate_hz
        if u <= 1.0 and self.state_time_s() <= window:
            return ""
        what = f"profile {self.profile}" + (f" with {self.joints} joints" if self.joints > 1 else "")
        return (f"{what} cannot run at {rate_hz:g} Hz on a {self.bus_name()}: "
                f"one cycle is {self.cycle_bits} bits (worst-case stuffing), {100 * u:.0f} % of the bus, and "
                f"the state needs {1e6 * self.state_time_s():.0f} us on the wire against a receive window of "
                f"{1e6 * window:.0f} us (rx_budget {rx_budget:g}); at most {self.max_rate_hz(rx_budget):.0f} Hz")


def bus_load(profile: CanProfile, joints: int = 1) -> BusLoad:
    """The per-cycle traffic of ``profile``, for ``joints`` joints of its kind on one bus
    (see the module docstring)."""
    if isinstance(joints, bool) or not isinstance(joints, int) or joints < 1:
        raise ValueError(f"joints: expected a positive integer, got {joints!r}")
    for f in profile.sent_by("host"):
        if f.trigger == "cycle" and f.shared and joints > slots(f):
            raise ValueError(f"profile {profile.name}: shared frame {f.name} carries {slots(f)} joints, not {joints}")
    return arm_bus_load([profile] * joints)


def arm_bus_load(profiles: Sequence[CanProfile]) -> BusLoad:
    """The per-cycle traffic of one bus whose joints run ``profiles`` (one each, at their
    node IDs; joint types may differ): each shared frame once, every other frame per joint."""
    if not profiles:
        raise ValueError("an arm needs at least one joint")
    rate, drate = profiles[0].bitrate, profiles[0].data_bitrate
    shared: dict[int, FrameSpec] = {}   # once per cycle for all joints
    window_shared: dict[int, FrameSpec] = {}
    cycle: list[FrameSpec] = []
    window: list[FrameSpec] = []
    for p in profiles:
        s = p.sync_frame
        for f in p.sent_by("host"):
            if f.trigger != "cycle":
                continue
            if f.shared:
                shared.setdefault(f.can_id, f)
            else:
                cycle.append(f)
        if s is not None and s.shared:
            window_shared.setdefault(s.can_id, s)
        elif s is not None:          # each joint's command doubling as the sync
            window.append(s)
        cycle += p.cyclic_device_frames
        window += p.cyclic_device_frames
    cycle = list(shared.values()) + cycle
    window = list(window_shared.values()) + window

    def bits(frames: list[FrameSpec], stuffing: bool = True) -> int:
        return sum(sum(frame_phase_bits(f, stuffing)) for f in frames)

    def seconds(frames: list[FrameSpec]) -> float:
        return sum(frame_time_s(f, rate, drate) for f in frames)
    periodic = sum(frame_time_s(f, rate, drate) * 1000.0 / f.period_ms
                   for p in profiles for f in p.frames if f.trigger == "periodic" and f.period_ms > 0)
    name = " + ".join(dict.fromkeys(p.name for p in profiles))
    return BusLoad(name, len(profiles), rate, drate, any(p.fd for p in profiles), bits(cycle), bits(window),
                   bits(cycle, False), seconds(cycle), seconds(window), periodic)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m svea_control.hal.bus_load PROFILE --rate HZ``: the bus load of a cycle."""
    from ..core.config import ConfigError, resolve_config

    ap = parser("python -m svea_control.hal.bus_load",
                "Per-cycle CAN traffic of a profile (worst-case bit stuffing) and the highest rate it allows.",
                examples=("python -m svea_control.hal.bus_load dlr_bench --rate 3000",
                          "python -m svea_control.hal.bus_load dlr_bench_fd --rate 3000",
                          "python -m svea_control.hal.bus_load dlr_bench_fd --rate 1000 --joints 7",
                          "python -m svea_control.hal.bus_load config/can/cia402_cst.yaml --rate 1000 --rx-budget 0.5"),
                exit_codes="0 the profile fits the rate; 1 it does not; 2 bad input (unreadable profile, bad option)")
    ap.add_argument("profile", help="profile file, or a name under config/can (e.g. dlr_bench)")
    ap.add_argument("--rate", type=float, default=1000.0, help="cycle rate [Hz]")
    ap.add_argument("--rx-budget", type=float, default=0.6, help="fraction of the period for the state to arrive")
    ap.add_argument("--joints", type=int, default=1, help="joints of the profile's kind on the bus, one node ID each")
    a = parse_args(ap, argv)
    if not (a.rate > 0 and 0 < a.rx_budget <= 1):
        ap.error("--rate must be > 0 and --rx-budget in (0, 1]")
    if a.joints < 1:
        ap.error("--joints must be >= 1")
    try:
        b = bus_load(load_profile(resolve_config(a.profile, "can")), a.joints)
    except (ConfigError, ProfileError, OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    who = f"{b.profile}" + (f", {b.joints} joints" if b.joints > 1 else "")
    print(f"{who}: {b.cycle_bits} bits per cycle ({b.cycle_bits_nominal} without stuffing), "
          f"{1e6 * b.cycle_s:.1f} us on the wire, state {1e6 * b.state_time_s():.1f} us; at {a.rate:g} Hz "
          f"{100 * b.utilization(a.rate):.0f} % of the {b.bus_name()}; at most {b.max_rate_hz(a.rx_budget):.0f} Hz "
          f"(rx_budget {a.rx_budget:g})")
    why = b.check(a.rate, a.rx_budget)
    if why:
        print(why)
    return 1 if why else 0


if __name__ == "__main__":
    raise SystemExit(main())
