"""The device side of a CAN profile over a python-can bus, backed by the simulated
plant: it answers the HAL as the joint's firmware would.

On each sync (or each command, for a profile without sync) the joint advances the
plant one control period with the motor torque it last received (zero unless
enabled), samples its sensors and sends the profile's state frames.  Enabling
follows the profile's own handshake: when the host fields match a step's ``set``
values, the device fields take that step's ``expect`` values.  Heartbeats go out at
their period.  :class:`FaultInjection` makes it misbehave on purpose: dropped,
delayed or corrupted frames (wrong DLC, unknown IDs), error frames, bus-off, a
raised fault, or silence.
"""

from __future__ import annotations

import random
import threading
import time
from dataclasses import dataclass
from typing import Callable

import can
import numpy as np

from svea_control.core.params import ActuatorParams, ConfigError
from svea_control.core.signals import quantize
from svea_control.hal.codec import decode, encode
from svea_control.hal.profile import FD_LENGTHS, CanProfile, FrameSpec

from .bench_model import BenchParams
from .plant import FJRPlant, PlantParams

ERROR_CLASS = {"bus_off": 0x040, "error_passive": 0x004, "restarted": 0x100}


@dataclass
class FaultInjection:
    """What the virtual joint does wrong (all off by default)."""

    drop_rate: float = 0.0        # fraction of state frames not sent
    delay_s: float = 0.0          # state frames sent this long after the sync
    wrong_dlc_rate: float = 0.0   # fraction of state frames sent short (FD: the next shorter FD length)
    unknown_id_rate: float = 0.0  # per cycle, an extra frame with an ID the profile does not know
    error_frame: str = ""         # once, at the next sync: bus_off | error_passive | restarted
    silent: bool = False          # stop answering (no state, no heartbeat)
    fault: bool = False           # raise the profile's fault indication and drop the torque
    error_passive_esi: bool = False   # flag its CAN FD frames error passive (ESI), as a node past 127 errors
    heartbeat_loss: bool = False  # stop the heartbeat, keep answering
    overcurrent: bool = False     # CiA 402 drive: EMCY 0x2310 (over-current) and FAULT at the next sync
    seed: int = 0


class DeviceThread:
    """The device's own thread: each frame from :attr:`bus` to :meth:`handle`, and
    :meth:`heartbeat` in between, until :meth:`stop`."""

    bus: can.BusABC
    thread_name = "virtual-joint"
    _stop: threading.Event
    _thread: threading.Thread | None

    def handle(self, msg: can.Message) -> None:
        raise NotImplementedError

    def heartbeat(self) -> None:
        raise NotImplementedError

    def start(self, on_thread_start: Callable[[], None] | None = None) -> None:
        self._on_thread_start = on_thread_start
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=self.thread_name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        if getattr(self, "_on_thread_start", None) is not None:
            self._on_thread_start()
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.005)
            if msg is not None:
                self.handle(msg)
            self.heartbeat()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


class VirtualJoint(DeviceThread):
    """Device side of ``profile`` on ``bus``; call :meth:`start` (a thread) or
    :meth:`handle` per received frame."""

    def __init__(self, bus: can.BusABC, profile: CanProfile, actuator: ActuatorParams, plant: PlantParams,
                 rate_hz: float, q0: float = 0.0, substeps: int | None = None,
                 faults: FaultInjection | None = None, clock: Callable[[], float] = time.monotonic,
                 encoder_resolution: float = 0.0, lockstep: bool = False, bench: BenchParams | None = None) -> None:
        if actuator.n != 1:
            raise ValueError("a virtual joint is one joint (actuator.n must be 1)")
        if bench is not None and (bench.measures or bench.actuates):
            raise ConfigError("bench", "the virtual CAN joint models the bench's Stribeck friction only, not its "
                                       "sensor or motor-side effects: run those with the plant node (without "
                                       "--hardware)")
        self.plant = FJRPlant(actuator, plant, bench=bench)
        self.T = 1.0 / rate_hz
        self.substeps = substeps or self.plant.substeps_for(self.T)
        self.x = self.plant.rest_state(np.array([q0]))
        self.enc_res = encoder_resolution
        self.tau_ext = 0.0
        self.tau_ext_at: Callable[[int], float] | None = None   # external torque at sync k (0-based)
        self._init_device(bus, profile, faults, clock, lockstep)

    def _init_device(self, bus: can.BusABC, profile: CanProfile, faults: FaultInjection | None,
                     clock: Callable[[], float], lockstep: bool) -> None:
        """The device side's own state: host fields, device fields, the handshake, faults."""
        self.bus, self.profile, self.clock = bus, profile, clock
        self.faults = faults or FaultInjection()
        self._rng = random.Random(self.faults.seed)
        self._by_id = profile.by_id()
        self._host: dict[str, dict[str, float]] = {f.name: {} for f in profile.sent_by("host")}
        self._dev_raw: dict[tuple[str, str], int] = {}
        self.tau_m_cmd = 0.0
        self.tau_m_applied = 0.0
        self.counter = 0
        self.enabled = False
        self.syncs = 0
        self.periods = 0          # control periods integrated
        # lockstep: a period is integrated only when its command arrives (a sync alone is
        # answered with the unchanged state), and tau_ext is indexed by the periods
        # integrated: the run does not depend on how many syncs the host sent meanwhile
        self.lockstep = bool(lockstep)
        if self.lockstep and (profile.sync_frame is None or profile.command_is_sync):
            raise ValueError(f"lockstep needs a profile with a sync frame of its own ({profile.name} has none)")
        self.sent = 0
        self._advanced = False
        self._started = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._next_hb = {f.name: clock() for f in profile.sent_by("device") if f.trigger == "periodic"}
        self._initial_status()
        self.lock = threading.Lock()

    # -- device fields and the handshake ---------------------------------------------------------
    def _initial_status(self) -> None:
        for fr in self.profile.sent_by("device"):
            for f in fr.fields:
                if f.name in ("status", "statusword"):
                    self._dev_raw[(fr.name, f.name)] = 0x40 if f.name == "statusword" else 0

    def _apply_expect(self, e) -> None:
        key = (e.frame, e.field)
        old = self._dev_raw.get(key, 0)
        self._dev_raw[key] = (old & ~e.mask) | e.value if e.mask is not None else e.value

    def _on_host_fields(self) -> None:
        """Match the host's current field values against the handshake steps."""
        if self.faults.fault:
            return
        for what, steps in self.profile.handshake.items():
            for i, st in enumerate(steps):
                if st.set and all(self._host[fr].get(fl) == v for fr, fl, v in st.set):
                    for e in st.expect:
                        self._apply_expect(e)
                    if what == "enable":
                        self.enabled = i == len(steps) - 1
                    else:
                        self.enabled = False

    def _raise_fault(self) -> None:
        for f in self.profile.faults:
            e = f.expect
            if f.invert:
                self._dev_raw[(e.frame, e.field)] = (e.value ^ (e.mask if e.mask is not None else 1)) or 1
            else:
                self._apply_expect(e)
        self.enabled = False

    def clear_fault(self) -> None:
        """The fault is gone (as after the firmware's fault reset): indications back to 'none', disabled."""
        self._initial_status()
        for f in self.profile.faults:
            e = f.expect
            if f.invert:
                self._dev_raw[(e.frame, e.field)] = e.value
            elif (e.frame, e.field) not in self._dev_raw or e.mask is not None:
                old = self._dev_raw.get((e.frame, e.field), 0)
                self._dev_raw[(e.frame, e.field)] = old & ~(e.mask if e.mask is not None else 0)
        self.enabled = False

    # -- the cycle --------------------------------------------------------------------------------
    def _advance(self) -> None:
        tau = self.tau_m_cmd if self.enabled and not self.faults.fault else 0.0
        lim = float(self.plant.actuator.tau_m_max[0])
        self.tau_m_applied = min(max(tau, -lim), lim)
        x = self.x
        self.x = self.plant.step(x, np.array([self.tau_m_applied]), np.array([self.tau_ext]), self.T / self.substeps,
                                 self.substeps)

    def sensor_values(self) -> dict[str, float]:
        x = self.x
        tj = float(self.plant.tau_j(x)[0])
        q = float(quantize(x[0], self.enc_res)[0])
        th = float(quantize(x[2], self.enc_res)[0])
        return {"q": q, "qdot": float(x[1, 0]), "theta": th, "thetadot": float(x[3, 0]), "tau_j": tj,
                "deflection": th - q, "tau_m_actual": self.tau_m_applied, "counter": float(self.counter)}

    def _send(self, fr: FrameSpec, values: dict[str, float]) -> None:
        vals = dict(values)
        for f in fr.fields:
            if (fr.name, f.name) in self._dev_raw:
                vals[f.name] = self._dev_raw[(fr.name, f.name)] * f.scale + f.offset
        data, _ = encode(fr, vals)
        if self.faults.wrong_dlc_rate and self._rng.random() < self.faults.wrong_dlc_rate and fr.dlc > 0:
            # one byte short; an FD frame the next shorter FD length (what a bus can carry)
            data = data[:max(n for n in FD_LENGTHS if n < fr.dlc)] if fr.fd else data[:-1]
        try:
            self.bus.send(can.Message(arbitration_id=fr.can_id, data=data, is_extended_id=fr.extended,
                                      dlc=len(data), is_fd=fr.fd, bitrate_switch=fr.brs,
                                      error_state_indicator=fr.fd and self.faults.error_passive_esi), timeout=0.01)
            self.sent += 1
        except can.CanError:
            pass

    def _advance_period(self) -> None:
        """x_k -> x_{k+1} with the command held over the period (once per period)."""
        if self._advanced or not self._started:
            return
        if self.tau_ext_at is not None:
            self.tau_ext = float(self.tau_ext_at(self.periods if self.lockstep else self.syncs - 1))
        self._advance()
        self._advanced = True
        self.periods += 1

    def _on_sync(self) -> None:
        # normally already advanced when the period's command arrived (so the answer
        # to the sync goes out at once); a period without a command holds the last one
        # (lockstep: a period without a command is not integrated)
        if not self.lockstep:
            self._advance_period()
        self._advanced = False
        self._started = True
        self.syncs += 1
        f = self.faults
        if f.fault:
            self._raise_fault()
        if f.error_frame:
            cls = ERROR_CLASS[f.error_frame]
            data = bytes([0, 0x10 if f.error_frame == "error_passive" else 0, 0, 0, 0, 0, 0, 0])
            self.bus.send(can.Message(arbitration_id=cls, data=data, is_error_frame=True, is_extended_id=False))
            f.error_frame = ""
        if f.silent:
            return
        if f.delay_s:
            time.sleep(f.delay_s)
        values = self.sensor_values()
        for fr in self.profile.cyclic_device_frames:
            if f.drop_rate and self._rng.random() < f.drop_rate:
                continue
            self._send(fr, values)
        if f.unknown_id_rate and self._rng.random() < f.unknown_id_rate:
            used = set(self._by_id)
            cid = next(i for i in range(0x7FF, 0, -1) if i not in used)
            self.bus.send(can.Message(arbitration_id=cid, data=b"\x00" * 8, is_extended_id=False))

    def handle(self, msg: can.Message) -> None:
        """React to one frame from the bus."""
        if msg.is_error_frame:
            return
        fr = self._by_id.get(msg.arbitration_id)
        if fr is None or fr.sender != "host":
            return
        try:
            vals = decode(fr, bytes(msg.data))
        except ValueError:
            return
        with self.lock:
            sync = self.profile.sync_frame
            # the command itself starts the cycle (no sync frame, or the command is the sync):
            # the period it ends ran under the last command; its torque applies from now on
            command_starts = "tau_m" in vals and (sync is None or fr is sync)
            if command_starts:
                self._on_sync()
            if fr.fields:
                self.take_host(fr, vals)
                if "tau_m" in vals:
                    # the period this command applies over is integrated now, so that the
                    # next sync is answered at once (where the command is the sync, too)
                    self._advance_period()
            if fr is sync and not command_starts:
                self._on_sync()

    def take_host(self, fr: FrameSpec, vals: dict[str, float]) -> None:
        """The host's field values of one frame: the command, the counter, the handshake."""
        self._host[fr.name].update(vals)
        if "tau_m" in vals:
            self.tau_m_cmd = vals["tau_m"]
        if "counter" in vals:
            self.counter = int(vals["counter"])
        self._on_host_fields()

    def heartbeat(self) -> None:
        if self.faults.silent or self.faults.heartbeat_loss:
            return
        now = self.clock()
        for fr in self.profile.sent_by("device"):
            if fr.trigger == "periodic" and now >= self._next_hb[fr.name]:
                self._next_hb[fr.name] = now + fr.period_ms * 1e-3
                self._send(fr, {"nmt_state": 5.0})
