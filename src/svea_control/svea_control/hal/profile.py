"""CAN profiles: the frame map of a joint as data (``config/can/*.yaml``).

A profile names each frame (CAN ID, which side sends it, when, DLC) and the byte
layout of its fields (start byte, type, byte order, scaling to SI units:
``physical = raw * scale + offset``).  Field names carry the meaning the HAL
needs; the device side must provide ``q``, ``theta`` and ``tau_j`` (or
``deflection``), may provide ``qdot``, ``thetadot``, ``status``/``fault`` words and a
``counter``; the host side must provide ``tau_m``.  ``handshake`` lists the steps of
enabling and disabling (set host fields, expect device fields); ``faults`` lists
device field bits that mean a fault.  :func:`load_profile` validates everything
and names the frame and field of any error.

A frame may be CAN FD (``fd: true``): its ``dlc`` (the payload length in bytes, as
python-can's) is then one of the FD lengths up to 64, and ``brs`` (default true) sends its
payload at the profile's ``data_bitrate``, which an FD profile with the bit-rate switch
must give.  The command frame may double as the sync (``sync: true``): the device samples
and answers when it arrives, and the torque it carries applies from then on, so the host
sends each answer at the next tick (one period later than with a sync frame of its own).

A CANopen profile (a ``canopen:`` section: ``node_id``, the drive's ``eds`` file relative to
the profile, ``bringup_timeout_s``) names the object of each PDO field (``object: 0x6041`` or
``"0x2010:00"``); the drive is then set up from its EDS through the ``canopen`` library before
the cycle starts (:mod:`~svea_control.hal.cia402`), and the enable, disable and fault-reset
sequences are CiA 402's (from ``canopen``'s state tables) unless the profile gives its own.

Several joints on one bus: a profile's frame IDs are those of its ``node_id`` (default 1);
:meth:`CanProfile.for_node` moves them to another node (ID + node - node_id, as CANopen's
COB-IDs), and :func:`check_bus` refuses joints whose frames collide.  A ``shared: true``
host frame goes once per cycle for every joint (a field-less sync is shared by default);
its per-joint fields give a ``stride``, so that node ``node_id + i`` has its field ``i``
strides on (a broadcast command carrying every joint's torque).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

TYPES: dict[str, tuple[str, int]] = {"int8": ("b", 1), "uint8": ("B", 1), "int16": ("h", 2), "uint16": ("H", 2),
                                     "int32": ("i", 4), "uint32": ("I", 4), "float32": ("f", 4)}
SENDERS = ("host", "device")
TRIGGERS = ("cycle", "sync", "event", "periodic")
DEVICE_REQUIRED = ("q", "theta")
TORQUE_FIELDS = ("tau_j", "deflection")
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
"""The payload lengths a CAN FD frame can carry (DLC 0..15)."""


class ProfileError(ValueError):
    """An invalid profile; the message names the file, frame and field."""


@dataclass(frozen=True)
class FieldSpec:
    name: str
    start: int
    type: str
    scale: float = 1.0
    offset: float = 0.0
    byte_order: str = "little"
    unit: str = ""
    object: tuple[int, int] | None = None   # CANopen: the (index, subindex) mapped here
    stride: int = 0              # a shared frame's per-joint field: the next joint's is this many bytes on

    @property
    def size(self) -> int:
        return TYPES[self.type][1]

    @property
    def struct_code(self) -> str:
        return ("<" if self.byte_order == "little" else ">") + TYPES[self.type][0]

    @property
    def raw_range(self) -> tuple[float, float]:
        t = self.type
        if t == "float32":
            return -3.4e38, 3.4e38
        bits = 8 * self.size
        return (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if t.startswith("int") else (0, 2 ** bits - 1)


@dataclass(frozen=True)
class FrameSpec:
    name: str
    can_id: int
    sender: str
    trigger: str
    dlc: int
    fields: tuple[FieldSpec, ...]
    extended: bool = False
    period_ms: float = 0.0
    fd: bool = False             # a CAN FD frame
    brs: bool = False            # FD with the bit-rate switch: the payload at the data bit rate
    sync: bool = False           # the host's cyclic frame that starts the device's cycle
    shared: bool = False         # one frame for every joint on the bus (its ID is not the node's)

    def field(self, name: str) -> FieldSpec:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"frame {self.name}: no field {name!r}")


@dataclass(frozen=True)
class Expectation:
    frame: str
    field: str
    value: int
    mask: int | None = None

    def met(self, raw: int) -> bool:
        return (raw & self.mask) == self.value if self.mask is not None else raw == self.value


@dataclass(frozen=True)
class HandshakeStep:
    set: tuple[tuple[str, str, float], ...]       # (frame, field, value)
    expect: tuple[Expectation, ...] = ()
    timeout_ms: float = 200.0
    settle_cycles: int = 0       # states to let pass after the set before the expectation counts


@dataclass(frozen=True)
class FaultSpec:
    """A fault is present when the field matches ``expect`` (or, with ``invert``, when it does not)."""

    name: str
    expect: Expectation
    invert: bool = False

    def active(self, raw: int) -> bool:
        return self.expect.met(raw) != self.invert


@dataclass(frozen=True)
class CanopenSpec:
    """The CANopen side of a profile: the drive's node ID and its EDS file."""

    node_id: int
    eds: Path
    bringup_timeout_s: float = 5.0


@dataclass(frozen=True)
class CanProfile:
    name: str
    description: str
    bitrate: int
    frames: tuple[FrameSpec, ...]
    handshake: dict[str, tuple[HandshakeStep, ...]] = field(default_factory=dict)
    faults: tuple[FaultSpec, ...] = ()
    heartbeat_timeout_ms: float = 0.0
    source: str = ""
    data_bitrate: int = 0        # the FD data phase's bit rate; 0: the same as ``bitrate``
    canopen: CanopenSpec | None = None
    node_id: int = 1             # the node whose IDs the frames give

    def __post_init__(self) -> None:
        if not self.data_bitrate:
            object.__setattr__(self, "data_bitrate", self.bitrate)

    def for_node(self, node: int) -> "CanProfile":
        """The same joint at node ID ``node``: the ID of every frame that is not shared moves
        by ``node - node_id`` (CANopen's COB-ID = function code + node ID), and a shared
        frame's per-joint fields (``stride``) move to the node's slot, ``node - node_id``
        strides on.  Raises :class:`ProfileError` naming the frame that does not fit."""
        if node == self.node_id:
            return self
        where = f"{self.source or self.name}: node {node}"
        if self.canopen is not None:
            raise ProfileError(f"{where}: a CANopen profile takes its node ID from canopen.node_id; several "
                               "CiA 402 drives on one bus are not supported (one drive per hardware node)")
        if not 1 <= node <= 127:
            raise ProfileError(f"{where}: node IDs are 1..127")
        slot = node - self.node_id
        frames = []
        for f in self.frames:
            if not f.shared:
                cid = f.can_id + slot
                top = 0x1FFFFFFF if f.extended else 0x7FF
                if not 0 <= cid <= top:
                    raise ProfileError(f"{where}: frame {f.name} would have ID 0x{cid:X}, outside 0..0x{top:X}")
                frames.append(replace(f, can_id=cid))
                continue
            if slot < 0 and any(x.stride for x in f.fields):
                raise ProfileError(f"{where}: frame {f.name} carries per-joint fields from node {self.node_id} "
                                   "on; node IDs below it have no slot")
            fields, why = _at_slot(f, slot)
            if why:
                raise ProfileError(f"{where}: frame {f.name}, {why}; the frame has room for nodes "
                                   f"{self.node_id}..{self.node_id + slots(f) - 1}")
            frames.append(replace(f, fields=fields))
        return replace(self, frames=tuple(frames), node_id=node)

    @property
    def fd(self) -> bool:
        """Any frame is CAN FD: the bus must be opened for FD."""
        return any(f.fd for f in self.frames)

    def frame(self, name: str) -> FrameSpec:
        for f in self.frames:
            if f.name == name:
                return f
        raise KeyError(f"profile {self.name}: no frame {name!r}")

    def by_id(self) -> dict[int, FrameSpec]:
        return {f.can_id: f for f in self.frames}

    def sent_by(self, sender: str) -> tuple[FrameSpec, ...]:
        cache = self.__dict__.setdefault("_sent_by", {})   # a frozen profile: computed once per sender
        out = cache.get(sender)
        if out is None:
            out = cache[sender] = tuple(f for f in self.frames if f.sender == sender)
        return out

    def device_fields(self) -> dict[str, tuple[str, FieldSpec]]:
        """Field name -> (frame, spec) over every device frame."""
        return {fs.name: (fr.name, fs) for fr in self.sent_by("device") for fs in fr.fields}

    @cached_property
    def sync_frame(self) -> FrameSpec | None:
        """The frame on which the device samples: a field-less cyclic host frame, or the
        cyclic host frame marked ``sync: true`` (the command doubling as the sync)."""
        for f in self.sent_by("host"):
            if f.trigger == "cycle" and (f.sync or not f.fields):
                return f
        return None

    @cached_property
    def command_is_sync(self) -> bool:
        """The command frame doubles as the sync (see the module docstring)."""
        s = self.sync_frame
        return s is not None and any(x.name == "tau_m" for x in s.fields)

    @cached_property
    def cyclic_device_frames(self) -> tuple[FrameSpec, ...]:
        """The state frames the device sends once per cycle (answering sync or the command)."""
        return tuple(f for f in self.sent_by("device") if f.trigger == "sync")


def _at_slot(f: FrameSpec, slot: int) -> tuple[tuple[FieldSpec, ...], str]:
    """A shared frame's fields with its per-joint ones at ``slot``, and why they do not
    fit ('' when they do)."""
    fields = tuple(replace(x, start=x.start + slot * x.stride) if x.stride else x for x in f.fields)
    used: dict[int, str] = {}
    for x in fields:
        if x.start + x.size > f.dlc:
            return fields, f"field {x.name}: bytes {x.start}..{x.start + x.size - 1} run past the DLC {f.dlc}"
        for b in range(x.start, x.start + x.size):
            if b in used:
                return fields, f"field {x.name}: byte {b} overlaps field {used[b]}"
            used[b] = x.name
    return fields, ""


def slots(f: FrameSpec) -> int:
    """How many joints a shared frame carries: any (127) without per-joint fields, else
    the slots whose fields fit."""
    if not any(x.stride for x in f.fields):
        return 127
    n = 1
    while n < 127 and not _at_slot(f, n)[1]:
        n += 1
    return n


def _err(src: str, where: str, msg: str) -> ProfileError:
    return ProfileError(f"{src}: {where}: {msg}")


def _num(src: str, where: str, v: Any, *, integer: bool = False, lo: float | None = None,
         hi: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
        raise _err(src, where, f"expected {'an integer' if integer else 'a number'}, got {v!r}")
    if not math.isfinite(v):
        raise _err(src, where, f"must be finite, got {v!r}")
    if lo is not None and v < lo or hi is not None and v > hi:
        raise _err(src, where, f"must be in [{lo}, {hi}], got {v!r}")
    return v


def _field(src: str, frame: str, name: str, d: Any, dlc: int, default_order: str) -> FieldSpec:
    where = f"frame {frame}, field {name}"
    if not isinstance(d, Mapping):
        raise _err(src, where, "expected a mapping with start and type")
    unknown = set(d) - {"start", "type", "scale", "offset", "byte_order", "unit", "object", "stride"}
    if unknown:
        raise _err(src, where, f"unknown keys {sorted(unknown)}")
    if d.get("type") not in TYPES:
        raise _err(src, where, f"type must be one of {', '.join(TYPES)}, got {d.get('type')!r}")
    start = int(_num(src, where + ".start", d.get("start"), integer=True, lo=0, hi=max(0, dlc - 1)))
    scale = float(_num(src, where + ".scale", d.get("scale", 1.0)))
    if scale == 0.0:
        raise _err(src, where + ".scale", "must not be 0 (the value could not be decoded back)")
    offset = float(_num(src, where + ".offset", d.get("offset", 0.0)))
    order = d.get("byte_order", default_order)
    if order not in ("little", "big"):
        raise _err(src, where + ".byte_order", f"expected little or big, got {order!r}")
    stride = int(_num(src, where + ".stride", d.get("stride", 0), integer=True, lo=0, hi=64))
    f = FieldSpec(name, start, d["type"], scale, offset, order, str(d.get("unit", "")),
                  _object(src, where + ".object", d["object"]) if "object" in d else None, stride)
    if stride and stride < f.size:
        raise _err(src, where + ".stride", f"the next joint's field would overlap this one ({f.size} bytes), got "
                                           f"{stride}")
    if start + f.size > dlc:
        raise _err(src, where, f"bytes {start}..{start + f.size - 1} run past the frame's DLC {dlc}")
    return f


def _object(src: str, where: str, v: Any) -> tuple[int, int]:
    """A CANopen object reference: an index (0x6041) or "index:subindex" ("0x2010:00")."""
    try:
        if isinstance(v, int) and not isinstance(v, bool):
            idx, sub = v, 0
        elif isinstance(v, str):
            a, _, b = v.partition(":")
            idx, sub = int(a, 0), int(b, 0) if b else 0
        else:
            raise ValueError
    except ValueError:
        raise _err(src, where, f'expected an object index (0x6041) or "index:subindex", got {v!r}') from None
    if not 0x1000 <= idx <= 0xFFFF or not 0 <= sub <= 0xFF:
        raise _err(src, where, f"index 0x1000..0xFFFF and subindex 0..255, got 0x{idx:X}:{sub}")
    return idx, sub


def _canopen(src: str, d: Any, base: Path | None) -> CanopenSpec:
    if not isinstance(d, Mapping):
        raise _err(src, "canopen", "expected a mapping with node_id and eds")
    unknown = set(d) - {"node_id", "eds", "bringup_timeout_s"}
    if unknown:
        raise _err(src, "canopen", f"unknown keys {sorted(unknown)}")
    node_id = int(_num(src, "canopen.node_id", d.get("node_id"), integer=True, lo=1, hi=127))
    if not isinstance(d.get("eds"), str) or not d["eds"]:
        raise _err(src, "canopen.eds", f"expected the drive's EDS file name, got {d.get('eds')!r}")
    eds = Path(d["eds"]) if base is None else base / d["eds"]
    if not eds.is_file():
        raise _err(src, "canopen.eds", f"{eds}: no such file")
    timeout = float(_num(src, "canopen.bringup_timeout_s", d.get("bringup_timeout_s", 5.0), lo=0.1, hi=600.0))
    return CanopenSpec(node_id, eds, timeout)


def cia402_handshake(frames: Mapping[str, FrameSpec]) -> dict[str, tuple[HandshakeStep, ...]]:
    """Enable, disable and fault reset over the cyclic controlword, checked on the
    statusword, from ``canopen``'s CiA 402 state tables (:class:`canopen.profiles.p402.State402`):
    disable voltage (0x00: voltage off, in SWITCH ON DISABLED or FAULT, with bit 7 low so
    that the next step is a rising edge), fault reset (0x80: FAULT to SWITCH ON DISABLED),
    shutdown (0x06), switch on (0x07), enable operation (0x0F)."""
    from canopen.profiles.p402 import State402 as S

    def where(name: str) -> str:
        for fr in frames.values():
            if any(f.name == name for f in fr.fields):
                return fr.name
        raise KeyError(name)

    cw, sw = where("controlword"), where("statusword")

    def step(command: int, mask: int, value: int, settle: int = 0) -> HandshakeStep:
        return HandshakeStep(((cw, "controlword", float(command)),), (Expectation(sw, "statusword", value, mask),),
                             200.0, settle)

    def to(command: int, state: str) -> HandshakeStep:
        return step(command, *S.SW_MASK[state])

    # statusword bits 0-2 (ready to switch on, switched on, operation enabled) all clear:
    # NOT READY TO SWITCH ON, SWITCH ON DISABLED or FAULT; the drive must have seen the
    # command (two states) before the fault reset's rising edge follows
    reset = (step(S.CW_DISABLE_VOLTAGE, 0x07, 0x00, settle=2), to(S.CW_SWITCH_ON_DISABLED, "SWITCH ON DISABLED"))
    return {"enable": (*reset, to(S.CW_SHUTDOWN, "READY TO SWITCH ON"), to(S.CW_SWITCH_ON, "SWITCHED ON"),
                       to(S.CW_OPERATION_ENABLED, "OPERATION ENABLED")),
            "disable": (to(S.CW_SHUTDOWN, "READY TO SWITCH ON"),),
            "reset": reset}


def _ref(src: str, where: str, ref: str, frames: dict[str, FrameSpec], sender: str | None = None) -> tuple[str, str]:
    if not isinstance(ref, str) or "." not in ref:
        raise _err(src, where, f"expected frame.field, got {ref!r}")
    fr, fl = ref.split(".", 1)
    if fr not in frames:
        raise _err(src, where, f"{ref}: no frame {fr!r}")
    if sender is not None and frames[fr].sender != sender:
        raise _err(src, where, f"{ref}: frame {fr} is sent by the {frames[fr].sender}, expected the {sender}")
    try:
        frames[fr].field(fl)
    except KeyError:
        raise _err(src, where, f"{ref}: frame {fr} has no field {fl!r}") from None
    return fr, fl


def _expect(src: str, where: str, ref: str, v: Any, frames: dict[str, FrameSpec]) -> Expectation:
    fr, fl = _ref(src, where, ref, frames, "device")
    if isinstance(v, Mapping):
        return Expectation(fr, fl, int(_num(src, where + ".value", v.get("value"), integer=True)),
                           int(_num(src, where + ".mask", v.get("mask"), integer=True)))
    return Expectation(fr, fl, int(_num(src, where, v, integer=True)))


DBC_LAYOUT_KEYS = ("id", "dlc", "extended", "fd")
DBC_FIELD_OVERRIDES = ("scale", "offset", "unit")


def _dbc_type(src: str, where: str, sig: Any) -> tuple[int, str, str]:
    """(start byte, type, byte order) of a cantools signal the codec can carry: byte-aligned
    8/16/32-bit integers or 32-bit floats."""
    order = "little" if sig.byte_order == "little_endian" else "big"
    if sig.is_float:
        if sig.length != 32:
            raise _err(src, where, f"float signals must be 32 bits, got {sig.length}")
        t = "float32"
    else:
        if sig.length not in (8, 16, 32):
            raise _err(src, where, f"signals must be 8, 16 or 32 bits, got {sig.length}")
        t = f"{'' if sig.is_signed else 'u'}int{sig.length}"
    # cantools' start: the LSB for little endian, the MSB (DBC sawtooth numbering) for big endian
    if (order == "little" and sig.start % 8) or (order == "big" and sig.start % 8 != 7):
        raise _err(src, where, f"signals must start on a byte boundary, got start bit {sig.start} ({order} endian)")
    return sig.start // 8, t, order


def frames_from_dbc(path: Path, frames: Mapping[str, Any], src: str) -> dict[str, dict[str, Any]]:
    """The YAML frame entries with their layout filled in from the DBC at ``path``."""
    try:
        import cantools
        db = cantools.database.load_file(str(path), database_format="dbc", strict=True)
    except OSError as exc:
        raise _err(src, "dbc", f"{path}: {exc.strerror}") from exc
    except Exception as exc:  # noqa: BLE001 - cantools raises its own parse errors
        raise _err(src, "dbc", f"{path}: not a valid DBC file: {exc}") from exc
    out: dict[str, dict[str, Any]] = {}
    for name, fd in frames.items():
        where = f"frame {name}"
        if not isinstance(fd, Mapping):
            raise _err(src, where, "expected a mapping")
        given = [k for k in DBC_LAYOUT_KEYS if k in fd]
        if given:
            raise _err(src, where, f"{', '.join(given)} come from the DBC file; remove them here")
        try:
            msg = db.get_message_by_name(name)
        except KeyError:
            raise _err(src, where, f"no message {name!r} in {path.name}") from None
        overrides = fd.get("fields") or {}
        if not isinstance(overrides, Mapping):
            raise _err(src, where + ".fields", "expected a mapping of signal name -> overrides")
        signals = {sig.name: sig for sig in msg.signals}
        for fname, ov in overrides.items():
            if fname not in signals:
                raise _err(src, f"{where}, field {fname}", f"no signal {fname!r} in DBC message {name}")
            bad = set(ov or {}) - set(DBC_FIELD_OVERRIDES)
            if bad:
                raise _err(src, f"{where}, field {fname}", f"only {', '.join(DBC_FIELD_OVERRIDES)} may be set "
                                                          f"here (the layout comes from the DBC), got {sorted(bad)}")
        fields = {}
        for sig in msg.signals:
            start, t, order = _dbc_type(src, f"{where}, signal {sig.name}", sig)
            fields[sig.name] = {"start": start, "type": t, "byte_order": order, "scale": float(sig.scale),
                                "offset": float(sig.offset), "unit": sig.unit or "",
                                **(overrides.get(sig.name) or {})}
        out[name] = {**{k: v for k, v in fd.items() if k != "fields"}, "id": int(msg.frame_id),
                     "dlc": int(msg.length), "extended": bool(msg.is_extended_frame),
                     **({"fd": True} if getattr(msg, "is_fd", False) else {}), "fields": fields}
    return out


def profile_from_dict(d: Mapping[str, Any], source: str = "<profile>", base: Path | None = None) -> CanProfile:
    """Validate a profile mapping (see the module docstring); ``base``: the folder a
    ``dbc`` file name is relative to."""
    src = source
    if not isinstance(d, Mapping):
        raise _err(src, "profile", "expected a mapping")
    if "dbc" in d:
        if not isinstance(d["dbc"], str) or not d["dbc"]:
            raise _err(src, "dbc", f"expected a file name, got {d['dbc']!r}")
        if not isinstance(d.get("frames"), Mapping) or not d["frames"]:
            raise _err(src, "frames", "expected a non-empty mapping of frame name -> frame")
        dbc = Path(d["dbc"]) if base is None else base / d["dbc"]
        d = {**{k: v for k, v in d.items() if k != "dbc"}, "frames": frames_from_dbc(dbc, d["frames"], src)}
    for key in ("name", "frames"):
        if key not in d:
            raise _err(src, "profile", f"missing {key!r}")
    bitrate = int(_num(src, "bitrate", d.get("bitrate", 1_000_000), integer=True, lo=10_000, hi=1_000_000))
    data_bitrate = int(_num(src, "data_bitrate", d.get("data_bitrate", bitrate), integer=True, lo=bitrate,
                            hi=12_000_000))
    order = d.get("byte_order", "little")
    frames: dict[str, FrameSpec] = {}
    ids: dict[int, str] = {}
    if not isinstance(d["frames"], Mapping) or not d["frames"]:
        raise _err(src, "frames", "expected a non-empty mapping of frame name -> frame")
    for name, fd in d["frames"].items():
        where = f"frame {name}"
        if not isinstance(fd, Mapping):
            raise _err(src, where, "expected a mapping")
        unknown = set(fd) - {"id", "sender", "trigger", "dlc", "fields", "extended", "period_ms", "description",
                             "fd", "brs", "sync", "shared"}
        if unknown:
            raise _err(src, where, f"unknown keys {sorted(unknown)}")
        extended = bool(fd.get("extended", False))
        can_id = int(_num(src, where + ".id", fd.get("id"), integer=True, lo=0,
                          hi=0x1FFFFFFF if extended else 0x7FF))
        if can_id in ids:
            raise _err(src, where + ".id", f"0x{can_id:X} is already used by frame {ids[can_id]}")
        ids[can_id] = name
        if fd.get("sender") not in SENDERS:
            raise _err(src, where + ".sender", f"expected host or device, got {fd.get('sender')!r}")
        trig = fd.get("trigger", "cycle" if fd["sender"] == "host" else "sync")
        if trig not in TRIGGERS:
            raise _err(src, where + ".trigger", f"expected one of {', '.join(TRIGGERS)}, got {trig!r}")
        is_fd = fd.get("fd", False)
        if not isinstance(is_fd, bool):
            raise _err(src, where + ".fd", f"expected true or false, got {is_fd!r}")
        brs = fd.get("brs", is_fd)
        if not isinstance(brs, bool) or (brs and not is_fd):
            raise _err(src, where + ".brs", f"the bit-rate switch (true or false) is for CAN FD frames (fd: true), "
                                            f"got {brs!r}")
        dlc = int(_num(src, where + ".dlc", fd.get("dlc", 8), integer=True))
        if is_fd and dlc not in FD_LENGTHS:
            raise _err(src, where + ".dlc", f"CAN FD frames carry {', '.join(map(str, FD_LENGTHS))} bytes, got {dlc}")
        if not is_fd and not 0 <= dlc <= 8:
            raise _err(src, where + ".dlc", f"classic CAN frames carry 0..8 bytes, got {dlc} (more needs fd: true)")
        period = float(_num(src, where + ".period_ms", fd.get("period_ms", 0.0), lo=0.0))
        if trig == "periodic" and period <= 0.0:
            raise _err(src, where + ".period_ms", "a periodic frame needs period_ms > 0")
        fields = tuple(_field(src, name, fn, fv, dlc, order) for fn, fv in (fd.get("fields") or {}).items())
        used: dict[int, str] = {}
        for f in fields:
            for b in range(f.start, f.start + f.size):
                if b in used:
                    raise _err(src, f"frame {name}, field {f.name}", f"byte {b} overlaps field {used[b]}")
                used[b] = f.name
        sync = fd.get("sync", False)
        if not isinstance(sync, bool) or (sync and (fd["sender"] != "host" or trig != "cycle")):
            raise _err(src, where + ".sync", f"only a host frame sent every cycle (trigger: cycle) can be the sync "
                                             f"(true or false), got {sync!r}")
        shared = fd.get("shared", fd["sender"] == "host" and trig == "cycle" and not fields)
        if not isinstance(shared, bool) or (shared and fd["sender"] != "host"):
            raise _err(src, where + ".shared", f"only a host frame can be shared by the joints of a bus (true or "
                                               f"false; each joint sends its own state), got {shared!r}")
        if not shared and any(f.stride for f in fields):
            raise _err(src, where, "per-joint fields (stride) belong in a shared frame (shared: true)")
        frames[name] = FrameSpec(name, can_id, fd["sender"], trig, dlc, fields, extended, period, is_fd, brs, sync,
                                 shared)
    dev: dict[str, str] = {}
    for fr in frames.values():
        for f in fr.fields:
            if fr.sender == "device" and f.name in dev and f.name in DEVICE_REQUIRED + TORQUE_FIELDS:
                raise _err(src, f"frame {fr.name}, field {f.name}", f"also sent in frame {dev[f.name]}")
            if fr.sender == "device":
                dev.setdefault(f.name, fr.name)
    for need in DEVICE_REQUIRED:
        if need not in dev:
            raise _err(src, "frames", f"no device frame carries field {need!r}")
    if not any(t in dev for t in TORQUE_FIELDS):
        raise _err(src, "frames", "no device frame carries the joint torque (field tau_j or deflection)")
    for name in dev:
        if name in DEVICE_REQUIRED + TORQUE_FIELDS + ("qdot", "thetadot") and frames[dev[name]].trigger != "sync":
            raise _err(src, f"frame {dev[name]}", f"carries state field {name} but is not sent every cycle "
                                                  "(trigger: sync)")
    if not any(f.name == "tau_m" for fr in frames.values() if fr.sender == "host" for f in fr.fields):
        raise _err(src, "frames", "no host frame carries field 'tau_m' (the motor torque command)")
    syncs = [fr.name for fr in frames.values() if fr.sender == "host" and fr.trigger == "cycle"
             and (fr.sync or not fr.fields)]
    if len(syncs) > 1:
        raise _err(src, "frames", f"one sync per cycle, got {', '.join(syncs)} (a field-less cyclic host frame is "
                                  "a sync; sync: true makes another one)")
    marked = [fr for fr in frames.values() if fr.sync]
    if marked and not any(f.name == "tau_m" for f in marked[0].fields):
        raise _err(src, f"frame {marked[0].name}.sync", "the frame that doubles as the sync must be the command "
                                                         "(carry tau_m)")
    co = _canopen(src, d["canopen"], base) if "canopen" in d else None
    if co is not None:
        for fr in frames.values():
            if fr.fields and fr.trigger in ("cycle", "sync") and not all(f.object for f in fr.fields):
                miss = [f.name for f in fr.fields if not f.object]
                raise _err(src, f"frame {fr.name}", f"a CANopen profile names the object of every PDO field: "
                                                    f"{', '.join(miss)} has none (object: 0x....)")
    handshake: dict[str, tuple[HandshakeStep, ...]] = {}
    for what, steps in (d.get("handshake") or {}).items():
        if what not in ("enable", "disable", "reset"):
            raise _err(src, f"handshake.{what}", "expected enable, disable or reset")
        out = []
        for i, st in enumerate(steps or []):
            where = f"handshake.{what}[{i}]"
            sets = tuple((*_ref(src, where + ".set", k, frames, "host"), float(_num(src, where + ".set", v)))
                         for k, v in (st.get("set") or {}).items())
            exp = tuple(_expect(src, where + ".expect", k, v, frames) for k, v in (st.get("expect") or {}).items())
            out.append(HandshakeStep(sets, exp, float(_num(src, where + ".timeout_ms", st.get("timeout_ms", 200.0),
                                                          lo=1.0))))
        handshake[what] = tuple(out)
    if co is not None and not handshake:
        try:
            handshake = cia402_handshake(frames)
        except KeyError as exc:
            raise _err(src, "handshake", f"CiA 402 needs a host field controlword and a device field statusword "
                                         f"(no {exc.args[0]}), or a handshake of the profile's own") from None
    if "enable" not in handshake:
        raise _err(src, "handshake", "missing the enable sequence")
    faults = []
    for i, fd in enumerate(d.get("faults") or []):
        where = f"faults[{i}]"
        unknown = set(fd) - {"name", "field", "mask", "value", "invert"}
        if unknown:
            raise _err(src, where, f"unknown keys {sorted(unknown)}")
        faults.append(FaultSpec(str(fd.get("name", f"fault {i}")),
                                _expect(src, where, fd.get("field"), {"mask": fd.get("mask"), "value": fd.get("value")}
                                        if "mask" in fd else fd.get("value"), frames), bool(fd.get("invert", False))))
    hb = float(_num(src, "heartbeat_timeout_ms", d.get("heartbeat_timeout_ms", 0.0), lo=0.0))
    if any(f.brs for f in frames.values()) and "data_bitrate" not in d:
        raise _err(src, "data_bitrate", "CAN FD frames with the bit-rate switch need the data phase's bit rate "
                                        "(e.g. data_bitrate: 5000000)")
    node_id = int(_num(src, "node_id", d.get("node_id", co.node_id if co else 1), integer=True, lo=1, hi=127))
    if co is not None and node_id != co.node_id:
        raise _err(src, "node_id", f"{node_id} differs from canopen.node_id {co.node_id}")
    return CanProfile(str(d["name"]), str(d.get("description", "")), bitrate, tuple(frames.values()), handshake,
                      tuple(faults), hb, source, data_bitrate, co, node_id)


def check_bus(profiles: Sequence[CanProfile], joints: Sequence[str]) -> None:
    """Refuse joints (``profiles[i]`` for joint ``joints[i]``, each at its node) whose frames
    cannot share one bus: an ID used by two joints' own frames, or a shared frame that the
    joints do not agree on.  The message names both joints and the frame."""
    own: dict[int, tuple[str, str]] = {}
    shared: dict[int, tuple[str, FrameSpec]] = {}
    rates = {(p.bitrate, p.data_bitrate) for p in profiles}
    if len(rates) > 1:
        raise ProfileError(f"joints {', '.join(joints)}: one bus runs at one bit rate, the profiles give "
                           f"{', '.join(f'{a}/{b}' for a, b in sorted(rates))}")
    for p, j in zip(profiles, joints):
        for f in p.frames:
            if f.shared:
                if f.can_id in own:
                    o = own[f.can_id]
                    raise ProfileError(f"{j} (node {p.node_id}): shared frame {f.name} has ID 0x{f.can_id:X}, "
                                       f"which is {o[0]}'s frame {o[1]}")
                prev = shared.setdefault(f.can_id, (j, f))
                g = prev[1]
                if (g.name, g.dlc, g.fd, g.sync) != (f.name, f.dlc, f.fd, f.sync):
                    raise ProfileError(f"{j} (node {p.node_id}): shared frame ID 0x{f.can_id:X} is {f.name} "
                                       f"here and {g.name} for {prev[0]}")
                continue
            if f.can_id in own or f.can_id in shared:
                o = own.get(f.can_id) or (shared[f.can_id][0], shared[f.can_id][1].name)
                raise ProfileError(f"{j} (node {p.node_id}): frame {f.name} has ID 0x{f.can_id:X}, which is "
                                   f"{o[0]}'s frame {o[1]}; choose node IDs whose frames do not overlap")
            own[f.can_id] = (j, f.name)


def load_profile(path: str | Path) -> CanProfile:
    """Load and validate a profile YAML."""
    p = Path(path)
    try:
        d = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise ProfileError(f"{p}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise ProfileError(f"{p}: not valid YAML: {exc}") from exc
    return profile_from_dict(d, str(p), base=p.parent)
