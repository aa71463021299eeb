"""A virtual CiA 402 drive (cyclic synchronous torque) on ``canopen``'s local node,
backed by the simulated plant.

The drive's object dictionary is its EDS (the profile's ``canopen.eds``), served by
``canopen``'s SDO server; it answers NMT as a drive does (boot-up on reset, heartbeat
at the producer time 0x1017 from pre-operational on, reset communication restores the
communication objects 0x1000-0x1FFF to their EDS values).  When it goes OPERATIONAL it
builds its cyclic frames from the PDO mapping in its object dictionary -- whatever the
host wrote there over SDO -- and runs the plant as :class:`~.virtual_joint.VirtualJoint`
does: on each SYNC it sends its TPDOs (outside OPERATIONAL it answers no SYNC, applies
no torque and its plant holds still), and the target torque of an RPDO applies from its
arrival (transmission type 255), clamped to 0x6072.  The CiA 402 state machine runs in
the drive on the received controlword (IEC 61800-7-201 command decoding); the torque
reaches the plant only in OPERATION ENABLED with mode 10 displayed.

Faults (:class:`~.virtual_joint.FaultInjection` plus the arguments here): ``overcurrent``
sends EMCY 0x2310 and enters FAULT; ``heartbeat_loss`` stops the heartbeat while the PDOs
go on; ``fault`` enters FAULT with EMCY 0x1000; a drive built with ``modes`` without 10
lacks CST in 0x6502 and aborts a write of 10 to 0x6060; ``fixed_mapping`` accepts writes
to the PDO mapping objects and keeps its own mapping (as a vendor-locked drive does).
"""

from __future__ import annotations

import math
import struct
from typing import Any, Iterable

import can
import canopen
from canopen.objectdictionary import datatypes as dt
from canopen.profiles.p402 import State402

from svea_control.hal.profile import CanProfile, FieldSpec, FrameSpec

from .virtual_joint import VirtualJoint

TYPES = {dt.INTEGER8: "int8", dt.UNSIGNED8: "uint8", dt.INTEGER16: "int16", dt.UNSIGNED16: "uint16",
         dt.INTEGER32: "int32", dt.UNSIGNED32: "uint32", dt.REAL32: "float32"}
VELOCITY_UNIT = 1e-6     # rad/s per unit of 0x606C and 0x2011 (the EDS's note)
JOINT_TORQUE_UNIT = 1e-4  # Nm per unit of 0x2012
SW = {name: value for name, (mask, value) in State402.SW_MASK.items()}
REMOTE = 0x0200          # statusword bit 9: controlled over the bus
EMCY_OVERCURRENT = 0x2310  # continuous over-current (device output side)
EMCY_GENERIC = 0x1000


class _Node(canopen.LocalNode):
    """The local node, with a mapping that may be fixed."""

    fixed_mapping = False

    def set_data(self, index: int, subindex: int, data: bytes, check_writable: bool = False) -> None:
        if self.fixed_mapping and (0x1600 <= index < 0x1800 or 0x1A00 <= index < 0x1C00):
            self._find_object(index, subindex)   # accepted (no abort), not kept
            return
        super().set_data(index, subindex, data, check_writable)


class Cia402VirtualJoint(VirtualJoint):
    """The virtual drive of ``profile`` (a CANopen profile) on ``bus``; the remaining
    arguments as :class:`~.virtual_joint.VirtualJoint`'s."""

    def __init__(self, bus: can.BusABC, profile: CanProfile, *args: Any, modes: Iterable[int] = (8, 9, 10),
                 fixed_mapping: bool = False, **kwargs: Any) -> None:
        if profile.canopen is None:
            raise ValueError(f"profile {profile.name} has no canopen section")
        self.host_profile = profile
        spec = profile.canopen
        self.node_id = spec.node_id
        self.local = _Node(spec.node_id, str(spec.eds))
        self.local.fixed_mapping = bool(fixed_mapping)
        self.network = canopen.Network(bus)   # no notifier: handle() feeds it
        self.network.add_node(self.local)
        self.network.unsubscribe(0, self.local.nmt.on_command)   # NMT is handled here (boot-up, resets)
        self.modes = frozenset(int(m) for m in modes)
        self.state = "SWITCH ON DISABLED"
        self._cw_prev = 0
        self.emcy_sent: list[int] = []
        self.local.add_read_callback(self._on_read)
        self.local.add_write_callback(self._on_write)
        super().__init__(bus, self._profile_from_od(), *args, **kwargs)
        self.enabled = False
        self._tau_limit = self._torque_limit(self._raw(0x6072))

    # -- object dictionary ----------------------------------------------------------------------
    def _raw(self, index: int, sub: int = 0) -> int:
        obj = self.local.object_dictionary[index]
        var = obj if isinstance(obj, canopen.objectdictionary.ODVariable) else obj[sub]
        return int(var.decode_raw(self.local.get_data(index, sub)))

    def _on_read(self, index: int, subindex: int, od: Any) -> int | None:
        if index == 0x6041:
            return self.statusword()
        if index == 0x6061:
            return self.mode_display()
        if index == 0x6502:
            return sum(1 << (m - 1) for m in self.modes if m > 0)
        return None

    def _on_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        if index == 0x6060:
            (mode,) = struct.unpack("<b", data)
            if mode not in self.modes and mode != 0:
                raise canopen.SdoAbortedError(0x06090030)   # value range of parameter exceeded
        elif index == 0x6072:
            self._tau_limit = self._torque_limit(struct.unpack("<H", data)[0])

    def _torque_limit(self, permille: int) -> float:
        """Max torque 0x6072 [per mille of the rated torque 0x6076, mNm] in Nm."""
        return permille * self._raw(0x6076) * 1e-6

    @property
    def _beating(self) -> bool:
        """canopen's heartbeat producer is running."""
        return self.local.nmt._send_task is not None

    def mode_display(self) -> int:
        try:
            return self._raw(0x6060)
        except canopen.SdoAbortedError:
            return 0

    def statusword(self) -> int:
        return SW[self.state] | REMOTE

    def _units(self) -> dict[int, tuple[str, float]]:
        """Object -> (the field it carries, SI per unit): the drive's own scaling."""
        rated = self._raw(0x6076) * 1e-6
        theta = 2.0 * math.pi * self._raw(0x608F, 2) * self._raw(0x6091, 2) / (self._raw(0x608F, 1)
                                                                               * self._raw(0x6091, 1))
        return {0x6040: ("controlword", 1.0), 0x6071: ("tau_m", rated), 0x6041: ("statusword", 1.0),
                0x6061: ("mode_display", 1.0), 0x6064: ("theta", theta), 0x606C: ("thetadot", VELOCITY_UNIT),
                0x6077: ("tau_m_actual", rated), 0x2010: ("q", 2.0 * math.pi / self._raw(0x2013)),
                0x2011: ("qdot", VELOCITY_UNIT), 0x2012: ("tau_j", JOINT_TORQUE_UNIT)}

    def _profile_from_od(self) -> CanProfile:
        """The cyclic frames as the PDO mapping in the object dictionary has them now."""
        units = self._units()
        od = self.local.object_dictionary
        frames = [FrameSpec("sync", self._raw(0x1005) & 0x7FF, "host", "cycle", 0, ())]
        for com0, map0, sender, kind in ((0x1400, 0x1600, "host", "rpdo"), (0x1800, 0x1A00, "device", "tpdo")):
            for n in range(4):
                if com0 + n not in od:
                    continue
                cob = self._raw(com0 + n, 1)
                if cob & 0x80000000:
                    continue           # not valid
                fields, at = [], 0
                for s in range(1, self._raw(map0 + n, 0) + 1):
                    e = self._raw(map0 + n, s)
                    idx, sub, bits = e >> 16, (e >> 8) & 0xFF, e & 0xFF
                    obj = od[idx] if isinstance(od[idx], canopen.objectdictionary.ODVariable) else od[idx][sub]
                    name, scale = units.get(idx, (f"obj_{idx:04x}_{sub:02x}", 1.0))
                    fields.append(FieldSpec(name, at, TYPES[obj.data_type], scale, object=(idx, sub)))
                    at += bits // 8
                trig = "cycle" if sender == "host" else ("sync" if self._raw(com0 + n, 2) <= 240 else "event")
                frames.append(FrameSpec(f"{kind}{n + 1}", cob & 0x7FF, sender, trig, at, tuple(fields)))
        return CanProfile(f"{self.host_profile.name} (drive {self.node_id})", "", self.host_profile.bitrate,
                          tuple(frames))

    def _rebuild(self) -> None:
        self.profile = self._profile_from_od()
        self._by_id = self.profile.by_id()
        self._host = {f.name: {} for f in self.profile.sent_by("host")}
        self._dev_raw = {}

    # -- NMT --------------------------------------------------------------------------------------
    def _on_nmt(self, data: bytes) -> None:
        if len(data) < 2 or data[1] not in (0, self.node_id):
            return
        cmd, nmt = data[0], self.local.nmt
        if cmd in (0x81, 0x82):   # reset node / communication: back to the EDS values, boot-up
            for idx in list(self.local.data_store):
                if cmd == 0x81 or 0x1000 <= idx < 0x2000:
                    del self.local.data_store[idx]
            nmt.stop_heartbeat()
            self.state = "SWITCH ON DISABLED"
            self._power_off()
            self._tau_limit = self._torque_limit(self._raw(0x6072))
            nmt.send_command(0x82)        # boot-up message
            nmt.send_command(0x80)        # pre-operational: the heartbeat from 0x1017
            return
        was = nmt.state
        nmt.send_command(cmd)
        if nmt.state == "OPERATIONAL" and was != "OPERATIONAL":
            self._rebuild()
        if nmt.state != "OPERATIONAL":
            self._power_off()

    def _power_off(self) -> None:
        """No torque (the plant holds still until the drive is OPERATIONAL again)."""
        self.enabled = False
        self.tau_m_cmd = self.tau_m_applied = 0.0

    def heartbeat(self) -> None:
        """The heartbeat is canopen's producer; a loss (or silence) stops it."""
        nmt = self.local.nmt
        off = self.faults.silent or self.faults.heartbeat_loss
        if off and self._beating:      # also one the host's write of 0x1017 started
            nmt.stop_heartbeat()
        elif not off and not self._beating and nmt.state != "INITIALISING":
            period = self._raw(0x1017)
            if period:
                nmt.start_heartbeat(period)

    # -- the 402 state machine --------------------------------------------------------------------
    def _on_host_fields(self) -> None:
        cw = None
        for vals in self._host.values():
            if "controlword" in vals:
                cw = int(vals["controlword"])
        if cw is None:
            return
        rising_reset = cw & 0x80 and not self._cw_prev & 0x80
        self._cw_prev = cw
        s = self.state
        if s == "FAULT":
            if rising_reset and not self.faults.fault:
                s = "SWITCH ON DISABLED"
        elif cw & 0x82 == 0x00:                       # disable voltage
            s = "SWITCH ON DISABLED"
        elif cw & 0x86 == 0x02:                       # quick stop
            s = "QUICK STOP ACTIVE" if s == "OPERATION ENABLED" else "SWITCH ON DISABLED"
        elif cw & 0x87 == 0x06:                       # shutdown
            if s in ("SWITCH ON DISABLED", "SWITCHED ON", "OPERATION ENABLED"):
                s = "READY TO SWITCH ON"
        elif cw & 0x8F == 0x07:                       # switch on (disable operation)
            if s in ("READY TO SWITCH ON", "OPERATION ENABLED"):
                s = "SWITCHED ON"
        elif cw & 0x8F == 0x0F:                       # enable operation
            if s in ("READY TO SWITCH ON", "SWITCHED ON", "QUICK STOP ACTIVE"):
                s = "OPERATION ENABLED"
        self.state = s
        self.enabled = s == "OPERATION ENABLED" and self.mode_display() == 10

    def _enter_fault(self, code: int, register: int) -> None:
        if self.state != "FAULT":
            self.state = "FAULT"
            self.enabled = False
            self.local.emcy.send(code, register)
            self.emcy_sent.append(code)

    def _raise_fault(self) -> None:
        self._enter_fault(EMCY_GENERIC, 0x01)

    def clear_fault(self) -> None:
        """The cause is gone; the drive stays in FAULT until the host's fault reset."""
        self.enabled = self.enabled and self.state == "OPERATION ENABLED"

    def _initial_status(self) -> None:
        pass   # the statusword is the state machine's

    # -- the cycle --------------------------------------------------------------------------------
    def _advance(self) -> None:
        limit = self._tau_limit
        self.tau_m_cmd = min(max(self.tau_m_cmd, -limit), limit)
        super()._advance()

    def sensor_values(self) -> dict[str, float]:
        v = super().sensor_values()
        v["statusword"] = float(self.statusword())
        v["mode_display"] = float(self.mode_display())
        return v

    def _on_sync(self) -> None:
        if self.faults.overcurrent:
            self._enter_fault(EMCY_OVERCURRENT, 0x03)   # error register: generic + current
        super()._on_sync()

    def handle(self, msg: can.Message) -> None:
        """SDO and NMT to the local node; SYNC and RPDOs while OPERATIONAL."""
        if msg.is_error_frame or msg.is_extended_id:
            return
        cid = msg.arbitration_id
        if cid == 0:
            with self.lock:
                self._on_nmt(bytes(msg.data))
            return
        if cid == 0x600 + self.node_id:
            if not self.faults.silent:
                self.network.notify(cid, bytes(msg.data), msg.timestamp)
            return
        if self.local.nmt.state == "OPERATIONAL":
            super().handle(msg)
