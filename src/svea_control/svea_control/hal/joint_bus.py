"""The host side of the cyclic exchange with one joint over a python-can bus (or over
its port of a bus that several joints share, :class:`~.arm_bus.ArmBus`).

Each cycle: :meth:`JointBus.send_cycle` sends the profile's sync frame (if it has
one) and the cyclic host frames (the motor torque command, with a counter where the
profile has one); :meth:`JointBus.receive_state` collects the device's state frames
for that cycle until all have arrived or the deadline passes.  Where the command
doubles as the sync (:attr:`CanProfile.command_is_sync`), :meth:`JointBus.send_command`
only holds the answer, and the next :meth:`JointBus.send_cycle` sends it as the sync.  Everything that is
not a clean state frame is counted and dropped, never raised: unknown IDs, wrong
DLC, error frames (decoded: bus-off, error passive, restarted), frames of another
cycle.  ENOBUFS on send is retried within the cycle budget.  A profile's FD frames go
out as CAN FD (with the bit-rate switch where the profile says so); received FD frames
whose sender flags itself error passive (ESI) are counted.  Enabling runs the
profile's handshake steps one cycle at a time (:class:`Handshake`).

The joint is silent when no complete state arrived for ``silent_cycles`` cycles, or
no heartbeat for the profile's ``heartbeat_timeout_ms`` while the host was watching: after
the host itself stalled (no cycle for more than half that timeout, e.g. a starved process),
the heartbeat has the whole timeout again, so that the host's stall is not taken for the
joint's death (the command watchdog is what answers a stalled host).
"""

from __future__ import annotations

import errno
import threading
import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Callable

import can

from .codec import CodecError, codec_of, encode
from .profile import CanProfile, Expectation, FrameSpec, HandshakeStep

# SocketCAN error classes (linux/can/error.h), in the arbitration ID of an error frame
CAN_ERR_CRTL = 0x004
CAN_ERR_BUSOFF = 0x040
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20


@dataclass
class JointSample:
    """One cycle's decoded state (SI units), the raw values of integer fields, and
    the names of active faults."""

    values: dict[str, float]
    raw: dict[str, int]
    faults: list[str]
    received_at: float


class BusState(StrEnum):
    """The controller's error state, from the error frames (SocketCAN's CAN_ERR_*)."""

    ACTIVE = "active"
    ERROR_PASSIVE = "error_passive"
    BUS_OFF = "bus_off"


@dataclass
class BusCounts:
    frames_tx: int = 0
    frames_rx: int = 0
    unknown_id: int = 0
    bad_dlc: int = 0
    from_host_side: int = 0
    error_frames: int = 0
    bus_off: int = 0
    error_passive: int = 0
    restarted: int = 0
    enobufs_retries: int = 0
    tx_failed: int = 0
    rx_failed: int = 0          # a receive that raised (the driver reported an error)
    incomplete_cycles: int = 0
    late_frames: int = 0
    counter_mismatch: int = 0
    clipped: int = 0
    heartbeats: int = 0
    esi_frames: int = 0         # CAN FD frames whose sender flagged itself error passive (ESI)
    service_frames: int = 0     # frames of the device's other services (CANopen EMCY, SDO, NMT), handed on

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class Handshake:
    """Runs one handshake sequence (enable or disable), one step at a time: set the
    step's host fields, then wait (cycles) until the device fields meet the step's
    expectations (after its ``settle_cycles`` states) or its timeout passes."""

    def __init__(self, steps: tuple[HandshakeStep, ...], bus: "JointBus", clock: Callable[[], float]) -> None:
        self.steps, self.bus, self.clock = steps, bus, clock
        self.i = -1
        self.error = ""
        self.done = not steps
        self._t0 = 0.0
        self._settle = 0
        self._advance()

    def _advance(self) -> None:
        self.i += 1
        if self.i >= len(self.steps):
            self.done = True
            return
        st = self.steps[self.i]
        for fr, fl, v in st.set:
            self.bus.set_host_field(fr, fl, v)
        self._t0 = self.clock()
        self._settle = st.settle_cycles

    def update(self, sample: JointSample | None) -> None:
        """Call once per cycle with the cycle's sample."""
        if self.done or self.error:
            return
        st = self.steps[self.i]
        if sample is not None and self._settle > 0:
            self._settle -= 1
        elif sample is not None and all(e.met(sample.raw.get(f"{e.frame}.{e.field}", -1)) for e in st.expect):
            self._advance()
            return
        if (self.clock() - self._t0) * 1000.0 > st.timeout_ms:
            want = ", ".join(f"{e.frame}.{e.field}" + (f" & 0x{e.mask:X}" if e.mask is not None else "")
                             + f" == 0x{e.value:X}" for e in st.expect)
            got = ", ".join(f"{e.frame}.{e.field} = 0x{(sample.raw.get(f'{e.frame}.{e.field}', 0) if sample else 0):X}"
                            for e in st.expect)
            self.error = f"handshake step {self.i + 1}/{len(self.steps)} timed out after {st.timeout_ms:g} ms: " \
                         f"expected {want}, got {got or 'nothing'}"


@dataclass
class _Cycle:
    k: int
    got: dict[str, dict[str, float]] = field(default_factory=dict)
    raw: dict[str, int] = field(default_factory=dict)


class JointBus:
    """Host-side protocol of one joint on ``bus`` (see the module docstring)."""

    def __init__(self, bus: can.BusABC, profile: CanProfile, *, silent_cycles: int = 10,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.bus, self.profile, self.clock = bus, profile, clock
        self.counts = BusCounts()
        self._tx_lock = threading.RLock()   # the cycle thread and a command callback both send
        self._by_id = profile.by_id()
        self._device = {f.can_id for f in profile.sent_by("device")}
        self._state_frames = {f.name for f in profile.cyclic_device_frames}
        self._cyclic_host = [f for f in profile.sent_by("host") if f.trigger == "cycle" and f.fields]
        self._host_values: dict[str, dict[str, float]] = {f.name: {} for f in profile.sent_by("host")}
        self._cmd_frame, self._counter_in_cmd = self._command_frame()
        self.command_is_sync = profile.command_is_sync
        self.held_tau_m = 0.0       # command_is_sync: the answer the next sync carries
        self._counter_frames = [f.name for f in profile.cyclic_device_frames if any(x.name == "counter" for x in f.fields)]
        self.k = 0
        self._cycle = _Cycle(0)
        self._opened = False
        self.silent_cycles = silent_cycles
        self.missed_in_row = 0
        self.last_heartbeat = clock()
        # the host's own watch: a heartbeat counts as missing only for time the host was
        # looking (a host that stalled longer than half the timeout starts watching anew)
        self._watching_since = self._last_look = self.last_heartbeat
        self.bus_state = BusState.ACTIVE
        self.last_raw: dict[str, int] = {}
        #: several joints on the bus (:class:`~.arm_bus.ArmBus`): takes the profile's shared
        #: frames (the arm sends each once per cycle) instead of the bus
        self.shared_tx: Callable[[FrameSpec, dict[str, float]], bool] | None = None
        #: takes the frames the profile does not know (True: one of the device's services,
        #: e.g. :meth:`~.cia402.Cia402Link.dispatch`); the rest count as unknown IDs
        self.on_other: Callable[[can.Message], bool] | None = None

    def _command_frame(self) -> tuple[FrameSpec, bool]:
        for f in self._cyclic_host:
            if any(x.name == "tau_m" for x in f.fields):
                return f, any(x.name == "counter" for x in f.fields)
        raise ValueError(f"profile {self.profile.name}: no cyclic host frame with tau_m")

    # -- sending -------------------------------------------------------------------------------
    def set_host_field(self, frame: str, name: str, value: float) -> None:
        """Set a host field; an event frame is sent at once, a cyclic one carries it from the next cycle."""
        self._host_values[frame][name] = value
        fr = self.profile.frame(frame)
        if fr.trigger == "event":
            self._send(fr, self._host_values[frame], deadline=self.clock() + 0.002)

    def _send(self, fr: FrameSpec, values: dict[str, float], deadline: float) -> bool:
        if fr.shared and self.shared_tx is not None:
            return self.shared_tx(fr, values)
        with self._tx_lock:
            return self._send_locked(fr, values, deadline)

    def _send_locked(self, fr: FrameSpec, values: dict[str, float], deadline: float) -> bool:
        data, clipped = encode(fr, values)
        self.counts.clipped += len(clipped)
        msg = can.Message(arbitration_id=fr.can_id, data=data, is_extended_id=fr.extended, dlc=fr.dlc, is_fd=fr.fd,
                          bitrate_switch=fr.brs)
        while True:
            try:
                self.bus.send(msg, timeout=max(0.0, deadline - self.clock()))
                self.counts.frames_tx += 1
                return True
            except can.CanOperationError as exc:
                if getattr(exc, "error_code", None) == errno.ENOBUFS and self.clock() < deadline:
                    self.counts.enobufs_retries += 1
                    time.sleep(50e-6)
                    continue
                self.counts.tx_failed += 1
                return False
            except (can.CanError, OSError):   # OSError: an interface that raises the system's error
                self.counts.tx_failed += 1
                return False

    def send_cycle(self, tau_m: float | None, budget_s: float, drain: bool = True) -> bool:
        """Start cycle k+1: sync (if any), then every cyclic host frame; the command
        frame carries ``tau_m``, or is left out with ``tau_m=None`` (it was sent
        already this period by :meth:`send_command`).  ``drain=False``: send without
        reading the bus first (a last command on a bus whose receiving failed)."""
        if not self._opened:
            self.open_cycle(drain)
        self._opened = False
        deadline = self.clock() + budget_s
        ok = True
        sync = self.profile.sync_frame
        if self.command_is_sync:   # the command is the sync: the answer held, or ``tau_m``
            ok &= self._send_command_frame(self.held_tau_m if tau_m is None else tau_m, deadline)
        elif sync is not None:
            ok &= self._send(sync, {}, deadline)
        for fr in self._cyclic_host:
            if fr is self._cmd_frame:
                if tau_m is not None and not self.command_is_sync:
                    ok &= self.send_command(tau_m, budget_s)
                continue
            ok &= self._send(fr, dict(self._host_values[fr.name]), deadline)
        return ok

    def open_cycle(self, drain: bool = True) -> None:
        """The first half of :meth:`send_cycle`, before anything is sent: take what is
        still queued, and expect the next cycle's state.  An arm opens every joint's cycle
        before the shared sync goes out, so that no joint takes its new state as a late one."""
        # whatever is still queued answered an earlier sync (it came after that cycle's
        # deadline): taken for its status and heartbeats, but never as this cycle's state
        now = self.clock()
        if (now - self._last_look) * 1000.0 > 0.5 * self.profile.heartbeat_timeout_ms:
            self._watching_since = now
        self._last_look = now
        if drain:
            before = len(self._cycle.got)
            self.drain()
            self.counts.late_frames += len(self._cycle.got) - before
        with self._tx_lock:
            self.k += 1
            self._cycle = _Cycle(self.k)
        self._opened = True

    def send_command(self, tau_m: float, budget_s: float) -> bool:
        """The command frame now (as soon as the controller answered the state, so
        that it applies over the current period); counter = this cycle's.  Where the
        command doubles as the sync it is held for the next :meth:`send_cycle` instead."""
        if self.command_is_sync:
            self.held_tau_m = float(tau_m)
            return True
        return self._send_command_frame(tau_m, self.clock() + budget_s)

    def _send_command_frame(self, tau_m: float, deadline: float) -> bool:
        vals = dict(self._host_values[self._cmd_frame.name])
        vals["tau_m"] = tau_m
        if self._counter_in_cmd:
            vals["counter"] = self.k % 256
        return self._send(self._cmd_frame, vals, deadline)

    # -- receiving -----------------------------------------------------------------------------
    def _error_frame(self, msg: can.Message) -> None:
        self.counts.error_frames += 1
        cls = msg.arbitration_id
        if cls & CAN_ERR_BUSOFF:
            self.counts.bus_off += 1
            self.bus_state = BusState.BUS_OFF
        if cls & CAN_ERR_CRTL and len(msg.data) > 1 and msg.data[1] & (CAN_ERR_CRTL_RX_PASSIVE |
                                                                        CAN_ERR_CRTL_TX_PASSIVE):
            self.counts.error_passive += 1
            if self.bus_state != BusState.BUS_OFF:
                self.bus_state = BusState.ERROR_PASSIVE
        if cls & CAN_ERR_RESTARTED:
            self.counts.restarted += 1
            self.bus_state = BusState.ACTIVE

    def _take(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            self._error_frame(msg)
            return
        if msg.is_fd and msg.error_state_indicator:
            self.counts.esi_frames += 1
        fr = self._by_id.get(msg.arbitration_id)
        if fr is None:
            if self.on_other is not None and self.on_other(msg):
                self.counts.service_frames += 1
            else:
                self.counts.unknown_id += 1
            return
        if fr.sender != "device":
            self.counts.from_host_side += 1  # our own frames echoed (or another host): ignored
            return
        codec = codec_of(fr)
        try:
            vals, raws = codec.decode_with_raw(bytes(msg.data))
        except CodecError:
            self.counts.bad_dlc += 1
            return
        self.counts.frames_rx += 1
        raw = self._cycle.raw
        for i, key in codec.raw_keys:
            raw[key] = int(raws[i])
        if fr.trigger == "periodic":
            self.counts.heartbeats += 1
            self.last_heartbeat = self.clock()
            return
        if fr.name in self._state_frames:
            self._cycle.got[fr.name] = vals

    def receive_state(self, deadline: float) -> JointSample | None:
        """The cycle's state once all state frames arrived (None at the deadline)."""
        while len(self._cycle.got) < len(self._state_frames):
            # past the deadline, frames already queued are still taken (they came in time;
            # the host looked late), but nothing more is waited for
            left = max(0.0, deadline - self.clock())
            try:
                msg = self.bus.recv(timeout=left)
            except (can.CanError, OSError):
                self.counts.rx_failed += 1
                msg = None
            if msg is None:
                break
            self._take(msg)
        if len(self._cycle.got) < len(self._state_frames):
            self.counts.incomplete_cycles += 1
            self.missed_in_row += 1
            self.last_raw.update(self._cycle.raw)
            return None
        if self._counter_frames and self._counter_in_cmd:
            # the state answers the sync of this cycle; the counter echoes the last command seen
            c = [self._cycle.raw.get(f"{n}.counter") for n in self._counter_frames]
            if any(x is not None and x != (self.k - 1) % 256 and x != self.k % 256 for x in c):
                self.counts.counter_mismatch += 1
        self.missed_in_row = 0
        values: dict[str, float] = {}
        for v in self._cycle.got.values():
            values.update(v)
        self.last_raw.update(self._cycle.raw)
        faults = [f.name for f in self.profile.faults
                  if f"{f.expect.frame}.{f.expect.field}" in self.last_raw
                  and f.active(self.last_raw[f"{f.expect.frame}.{f.expect.field}"])]
        return JointSample(values, dict(self.last_raw), faults, self.clock())

    def drain(self) -> None:
        """Take whatever is queued without waiting (between cycles)."""
        while True:
            try:
                msg = self.bus.recv(timeout=0.0)
            except (can.CanError, OSError):
                return
            if msg is None:
                return
            self._take(msg)

    # -- liveness ------------------------------------------------------------------------------
    def silent(self) -> str:
        """'' while the joint answers; otherwise why it is considered dead."""
        if self.missed_in_row >= self.silent_cycles:
            return f"no complete state for {self.missed_in_row} cycles"
        hb = self.profile.heartbeat_timeout_ms
        now = self.clock()
        if hb > 0 and (now - max(self.last_heartbeat, self._watching_since)) * 1000.0 > hb:
            return f"no heartbeat for {(now - self.last_heartbeat) * 1000.0:.0f} ms (limit {hb:g} ms)"
        if self.bus_state == BusState.BUS_OFF:
            return "bus-off"
        return ""

    def expectation_met(self, e: Expectation) -> bool:
        raw = self.last_raw.get(f"{e.frame}.{e.field}")
        return raw is not None and e.met(raw)
