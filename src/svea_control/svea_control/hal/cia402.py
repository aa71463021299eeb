"""Bringing up a CiA 402 drive from its EDS through the ``canopen`` library.

:func:`bring_up` runs once on the host's bus before the cycle starts, with a
``can.Notifier`` feeding ``canopen``'s network for that time only:

1. NMT reset communication, until the drive's boot-up message (retried every 0.5 s);
2. SDO checks: the device type (0x1000) is CiA 402, the drive supports cyclic
   synchronous torque (0x6502 bit 9); the rated torque (0x6076) gives the scale of the
   profile's ``tau_m`` field (per mille of the rated torque), and the encoder resolution
   (0x608F) and gear (0x6091) the scale of ``theta`` -- a profile whose scales differ
   from the drive's is refused;
3. SDO settings: mode of operation 10 (0x6060, read back on 0x6061), the interpolation
   period (0x60C2, and 0x1006 in us), the torque limit 0x6072 from ``tau_m_max``, the
   heartbeat producer time (0x1017) from the profile's heartbeat frame;
4. the PDO mapping of every profile frame that names objects, written through
   ``canopen``'s PDO maps (RPDOs applied on arrival, TPDOs sent on every SYNC), the
   other PDOs disabled, and every map read back and compared: a drive that kept a
   mapping of its own is refused, naming the PDO;
5. NMT start, until a heartbeat says OPERATIONAL.

Each failed step raises :class:`Cia402Error` naming the object and what was found.
After it, :class:`Cia402Link` holds the ``canopen`` network without a notifier: the
cycle reads the bus itself (the profile's codec), and hands the frames the profile does
not know (EMCY, SDO, NMT) to :meth:`Cia402Link.dispatch`; an EMCY other than "no
error" calls ``on_emcy`` with the code and ``canopen``'s description of it.  No
``canopen`` thread or timer runs while the cycle does.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import can
import canopen
from canopen.emcy import EmcyError
from canopen.profiles.p402 import OperationMode

from .profile import CanProfile, FrameSpec

CST = OperationMode.CYCLIC_SYNCHRONOUS_TORQUE
"""Mode of operation 10, cyclic synchronous torque."""
TPDO_ON_SYNC = 1      # transmission type: after every SYNC
RPDO_ON_ARRIVAL = 255  # transmission type: event-driven, applied when it arrives
SDO_TIMEOUT_S = 1.0    # per SDO response (canopen's default 0.3 s; a busy drive or host may take longer)

logging.getLogger("canopen").setLevel(logging.WARNING)


class Cia402Error(RuntimeError):
    """The drive could not be brought up; the message names the step and the object."""


@dataclass
class BringUpReport:
    """What :func:`bring_up` found and set."""

    device_type: int = 0
    supported_modes: int = 0
    mode: int = 0
    rated_torque_mNm: int = 0
    max_torque_permille: int = 0
    interpolation: tuple[int, int] = (0, 0)       # 0x60C2: value, index (period = value * 10^index s)
    heartbeat_ms: int = 0
    pdos: dict[str, list[tuple[int, int, int]]] = field(default_factory=dict)   # frame -> (index, sub, bits)
    checked_scales: list[str] = field(default_factory=list)
    duration_s: float = 0.0

    def summary(self) -> str:
        v, i = self.interpolation
        return (f"CiA 402 drive up in {self.duration_s * 1e3:.0f} ms: mode {self.mode}, interpolation "
                f"{v}e{i} s, max torque {self.max_torque_permille} per mille of {self.rated_torque_mNm} mNm, "
                f"heartbeat {self.heartbeat_ms} ms, PDOs {', '.join(self.pdos)}")


def interpolation_period(T: float) -> tuple[int, int]:
    """0x60C2's (value, index) closest to the period ``T`` [s]: value an UNSIGNED8,
    index from -3 (ms) to -6 (us)."""
    best = (1, -3)
    for index in (-3, -4, -5, -6):
        value = round(T / 10.0 ** index)
        if 1 <= value <= 255 and abs(value * 10.0 ** index - T) < abs(best[0] * 10.0 ** best[1] - T):
            best = (value, index)
    return best


def _abort(what: str, exc: Exception) -> Cia402Error:
    if isinstance(exc, canopen.SdoAbortedError):
        return Cia402Error(f"{what}: the drive aborted the SDO transfer with 0x{exc.code:08X} ({exc})")
    return Cia402Error(f"{what}: {exc}")


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-6)


class Cia402Link:
    """The ``canopen`` network and remote node of a drive that is up (see the module
    docstring); :meth:`dispatch` takes the bus frames the profile does not know."""

    def __init__(self, network: canopen.Network, node: canopen.RemoteNode) -> None:
        self.network, self.node = network, node
        self.on_emcy: Callable[[int, str], None] = lambda code, text: None
        self.emcy_count = 0
        node.emcy.add_callback(self._emcy)

    def _emcy(self, err: EmcyError) -> None:
        if err.code == 0:     # "error reset / no error"
            return
        self.emcy_count += 1
        self.on_emcy(err.code, err.get_desc())

    def dispatch(self, msg: can.Message) -> bool:
        """Hand a frame to the node's services (EMCY, SDO, NMT); True if one of them takes it."""
        cid = msg.arbitration_id
        if msg.is_extended_id or cid not in self.network.subscribers:
            return False
        self.network.notify(cid, bytes(msg.data), msg.timestamp)
        return True


def _pdo_map(node: canopen.RemoteNode, fr: FrameSpec, node_id: int):
    """The node's PDO map that carries ``fr`` (from its COB-ID in the predefined connection set)."""
    if fr.sender == "device":
        maps, base, kind = node.tpdo, 0x180, "TPDO"
    else:
        maps, base, kind = node.rpdo, 0x200, "RPDO"
    n = (fr.can_id - node_id - base) // 0x100 + 1
    if (fr.can_id - node_id - base) % 0x100 or n not in maps:
        raise Cia402Error(f"frame {fr.name}: COB-ID 0x{fr.can_id:X} is not one of the drive's {kind}s of node "
                          f"{node_id} (0x{base + node_id:X} + n * 0x100)")
    return maps[n], f"{kind}{n}"


def _check_field(od: canopen.ObjectDictionary, fr: FrameSpec, f) -> None:
    idx, sub = f.object
    try:
        obj = od[idx] if isinstance(od[idx], canopen.objectdictionary.ODVariable) else od[idx][sub]
    except KeyError:
        raise Cia402Error(f"frame {fr.name}, field {f.name}: object 0x{idx:04X}:{sub:02X} is not in the "
                          "drive's EDS") from None
    if len(obj) != 8 * f.size:
        raise Cia402Error(f"frame {fr.name}, field {f.name}: object 0x{idx:04X}:{sub:02X} ({obj.name}) has "
                          f"{len(obj)} bits, the field {8 * f.size}")
    if not obj.pdo_mappable:
        raise Cia402Error(f"frame {fr.name}, field {f.name}: object 0x{idx:04X}:{sub:02X} ({obj.name}) cannot "
                          "be mapped to a PDO (EDS PDOMapping=0)")


def _map_pdos(node: canopen.RemoteNode, profile: CanProfile, report: BringUpReport) -> None:
    node_id = profile.canopen.node_id
    wanted = {}
    for fr in profile.frames:
        if fr.fields and fr.trigger in ("cycle", "sync"):
            for f in fr.fields:
                _check_field(node.object_dictionary, fr, f)
            wanted[fr.name] = (fr, *_pdo_map(node, fr, node_id))
    try:
        node.rpdo.read()
        node.tpdo.read()
    except (canopen.SdoAbortedError, canopen.SdoCommunicationError) as exc:
        raise _abort("reading the PDO configuration", exc) from exc
    used = {id(m) for _, m, _ in wanted.values()}
    for maps in (node.rpdo, node.tpdo):
        for m in maps.values():
            if id(m) not in used and m.enabled:
                m.enabled = False
                m.save()
    for name, (fr, m, label) in wanted.items():
        fields = sorted(fr.fields, key=lambda f: f.start)
        at = 0
        for f in fields:
            if f.start != at:
                raise Cia402Error(f"frame {fr.name}, field {f.name}: starts at byte {f.start}, but a PDO packs "
                                  f"its objects one after the other (byte {at} here)")
            at += f.size
        if at != fr.dlc:
            raise Cia402Error(f"frame {fr.name}: the mapped objects fill {at} bytes, the frame's DLC is {fr.dlc}")
        m.clear()
        for f in fields:
            m.add_variable(f.object[0], f.object[1], 8 * f.size)
        m.cob_id = fr.can_id
        m.trans_type = TPDO_ON_SYNC if fr.sender == "device" else RPDO_ON_ARRIVAL
        m.enabled = True
        want = [(f.object[0], f.object[1], 8 * f.size) for f in fields]
        try:
            m.save()
            m.read()    # read back over SDO: what the drive holds now
        except (canopen.SdoAbortedError, canopen.SdoCommunicationError) as exc:
            raise _abort(f"mapping {label} for frame {fr.name}", exc) from exc
        got = [(v.index, v.subindex, v.length) for v in m.map]
        if got != want or m.cob_id != fr.can_id or not m.enabled or m.trans_type != (
                TPDO_ON_SYNC if fr.sender == "device" else RPDO_ON_ARRIVAL):
            fmt = lambda xs: "[" + ", ".join(f"0x{i:04X}:{s:02X}/{b}" for i, s, b in xs) + "]"  # noqa: E731
            raise Cia402Error(f"{label} (frame {fr.name}) reads back as {fmt(got)}, COB-ID 0x{m.cob_id:X}, "
                              f"transmission type {m.trans_type}, {'enabled' if m.enabled else 'disabled'} after "
                              f"writing {fmt(want)}, COB-ID 0x{fr.can_id:X}: the drive keeps a mapping of its own "
                              "(a fixed or vendor-locked PDO mapping?)")
        report.pdos[fr.name] = got


def _field_of(profile: CanProfile, name: str):
    for fr in profile.frames:
        for f in fr.fields:
            if f.name == name and f.object:
                return f
    return None


def _sdo_settings(node: canopen.RemoteNode, profile: CanProfile, rate_hz: float, tau_m_max: float,
                  report: BringUpReport) -> None:
    sdo = node.sdo

    def read(idx: int, sub: int | None = None) -> int:
        try:
            return int(sdo[idx].raw if sub is None else sdo[idx][sub].raw)
        except (canopen.SdoAbortedError, canopen.SdoCommunicationError) as exc:
            raise _abort(f"reading 0x{idx:04X}" + ("" if sub is None else f":{sub:02X}"), exc) from exc

    def write(idx: int, value: int, sub: int | None = None, what: str = "") -> None:
        try:
            if sub is None:
                sdo[idx].raw = value
            else:
                sdo[idx][sub].raw = value
        except (canopen.SdoAbortedError, canopen.SdoCommunicationError) as exc:
            raise _abort(f"writing {value} to 0x{idx:04X}" + ("" if sub is None else f":{sub:02X}")
                         + (f" ({what})" if what else ""), exc) from exc

    od = node.object_dictionary
    report.device_type = read(0x1000)
    if report.device_type & 0xFFFF != 402:
        raise Cia402Error(f"device type 0x1000 = 0x{report.device_type:08X}: not a CiA 402 drive (profile "
                          f"{report.device_type & 0xFFFF})")
    if 0x6502 in od:
        report.supported_modes = read(0x6502)
        if not report.supported_modes >> (CST - 1) & 1:
            raise Cia402Error(f"the drive does not support cyclic synchronous torque (mode 10): supported drive "
                              f"modes 0x6502 = 0x{report.supported_modes:08X} has bit 9 clear")
    write(0x6060, CST, what="mode of operation: cyclic synchronous torque")
    report.mode = read(0x6061)
    if report.mode != CST:
        name = OperationMode.CODE2NAME.get(report.mode, "unknown")
        raise Cia402Error(f"the drive refuses mode 10 (cyclic synchronous torque): modes of operation display "
                          f"0x6061 = {report.mode} ({name}) after writing 10 to 0x6060")
    report.rated_torque_mNm = read(0x6076)
    if report.rated_torque_mNm <= 0:
        raise Cia402Error("motor rated torque 0x6076 = 0: the torque scale (per mille of it) is undefined")
    per_unit = report.rated_torque_mNm * 1e-6    # Nm per unit of 0x6071 / 0x6077
    for name in ("tau_m", "tau_m_actual"):
        f = _field_of(profile, name)
        if f is not None:
            if not _close(f.scale, per_unit):
                raise Cia402Error(f"field {name} (0x{f.object[0]:04X}) has scale {f.scale:g} Nm, but the drive "
                                  f"counts per mille of its rated torque 0x6076 = {report.rated_torque_mNm} mNm: "
                                  f"{per_unit:g} Nm")
            report.checked_scales.append(name)
    f = _field_of(profile, "theta")
    if f is not None and f.object[0] == 0x6064 and 0x608F in od and 0x6091 in od:
        inc, revs = read(0x608F, 1), read(0x608F, 2)
        motor, shaft = read(0x6091, 1), read(0x6091, 2)
        if inc and motor:
            rad = 2.0 * math.pi * revs * shaft / (inc * motor)
            if not _close(f.scale, rad):
                raise Cia402Error(f"field theta (0x6064) has scale {f.scale:g} rad, but the drive counts {inc} "
                                  f"increments per {revs} motor revolution(s) through a {motor}:{shaft} gear "
                                  f"(0x608F, 0x6091): {rad:g} rad at the link")
            report.checked_scales.append("theta")
    report.max_torque_permille = min(65535, int(math.floor(tau_m_max / per_unit)))
    write(0x6072, report.max_torque_permille, what="max torque, per mille of the rated torque")
    if 0x60C2 in od:
        v, i = interpolation_period(1.0 / rate_hz)
        write(0x60C2, v, 1, "interpolation time period value")
        write(0x60C2, i, 2, "interpolation time index")
        report.interpolation = (v, i)
    if 0x1006 in od:
        write(0x1006, int(round(1e6 / rate_hz)), what="communication cycle period [us]")
    hb = [fr for fr in profile.sent_by("device") if fr.trigger == "periodic"]
    if hb:
        report.heartbeat_ms = int(round(hb[0].period_ms))
        write(0x1017, report.heartbeat_ms, what="producer heartbeat time [ms]")


class _Heartbeats:
    """The drive's NMT state from its heartbeats (a boot-up is state 0)."""

    def __init__(self) -> None:
        self.state: int | None = None
        self._cv = threading.Condition()

    def __call__(self, can_id: int, data: bytes, timestamp: float) -> None:
        with self._cv:
            self.state = data[0] & 0x7F if data else None
            self._cv.notify_all()

    def after(self, send: Callable[[], None], state: int, timeout: float) -> bool:
        """Send (an NMT command), then wait until a heartbeat reports ``state``."""
        with self._cv:
            self.state = None
        send()
        with self._cv:
            return self._cv.wait_for(lambda: self.state == state, timeout)


def bring_up(bus: can.BusABC, profile: CanProfile, rate_hz: float, tau_m_max: float,
             timeout: float | None = None) -> tuple[Cia402Link, BringUpReport]:
    """NMT, SDO and PDO bring-up of the profile's drive on ``bus`` (see the module
    docstring); raises :class:`Cia402Error`."""
    if profile.canopen is None:
        raise Cia402Error(f"profile {profile.name} has no canopen section")
    spec = profile.canopen
    timeout = spec.bringup_timeout_s if timeout is None else timeout
    t0 = time.monotonic()
    report = BringUpReport()
    network = canopen.Network(bus)
    try:
        node = canopen.RemoteNode(spec.node_id, str(spec.eds))
    except Exception as exc:  # noqa: BLE001 - the EDS parser raises its own errors
        raise Cia402Error(f"{spec.eds}: not a valid EDS file: {exc}") from exc
    network.add_node(node)
    node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT_S
    heard = _Heartbeats()
    network.subscribe(0x700 + spec.node_id, heard)
    notifier = can.Notifier(bus, network.listeners, timeout=0.002)
    try:
        while not heard.after(lambda: node.nmt.send_command(0x82), 0, 0.5):   # reset communication
            if time.monotonic() - t0 > timeout:
                raise Cia402Error(f"no boot-up message from node {spec.node_id} within {timeout:g} s of NMT "
                                  "reset communication (is the drive powered, on this bus, with this node ID?)")
        _sdo_settings(node, profile, rate_hz, tau_m_max, report)
        _map_pdos(node, profile, report)
        if not heard.after(lambda: node.nmt.send_command(0x01), 5, max(1.0, 3.0 * report.heartbeat_ms * 1e-3)):
            state = canopen.nmt.NMT_STATES.get(heard.state, "silent (no heartbeat)") if heard.state is not None \
                else "silent (no heartbeat)"
            raise Cia402Error(f"node {spec.node_id} is {state} after NMT start, expected OPERATIONAL")
    finally:
        notifier.stop()
        network.unsubscribe(0x700 + spec.node_id, heard)
    for maps in (node.tpdo, node.rpdo):   # the cycle decodes the PDOs itself
        for m in maps.values():
            if m.cob_id in network.subscribers:
                network.unsubscribe(m.cob_id)
    report.duration_s = time.monotonic() - t0
    return Cia402Link(network, node), report
