"""Encoding and decoding of profile frames: SI values <-> CAN payload bytes.

``raw = round((physical - offset) / scale)`` for integer fields (saturated to the
type's range, counted as clipped), ``physical = raw * scale + offset`` back.
A payload of the wrong length raises :class:`CodecError` naming the frame.

Each frame is compiled once (:class:`FrameCodec`): its fields in one ``struct.Struct``
with the gaps as pad bytes, so that a cycle packs or unpacks a whole frame in one call.
A frame whose fields mix byte orders or overlap is coded field by field."""

from __future__ import annotations

import math
import struct
from typing import Mapping

from .profile import TYPES, FrameSpec


class CodecError(ValueError):
    """A payload that does not fit its frame (names frame and what is wrong)."""


class FrameCodec:
    """One frame's payload layout compiled: the fields in start order, their scales and
    offsets, the raw ranges of the integer ones, and one ``struct.Struct`` for the whole
    payload when the fields share a byte order and do not overlap (``struct`` is None
    otherwise: field by field)."""

    def __init__(self, frame: FrameSpec) -> None:
        self.frame = frame
        fs = tuple(sorted(frame.fields, key=lambda f: f.start))
        self.fields = fs
        self._spec = tuple((f.name, f.scale, f.offset, f.type != "float32", *f.raw_range) for f in fs)
        orders = {f.byte_order for f in fs}
        fits = all(a.start + a.size <= b.start for a, b in zip(fs, fs[1:])) and \
            (not fs or fs[-1].start + fs[-1].size <= frame.dlc)
        self.struct: struct.Struct | None = None
        if len(orders) <= 1 and fits:
            fmt, at = ("<" if orders != {"big"} else ">"), 0
            for f in fs:
                fmt += "x" * (f.start - at) + TYPES[f.type][0]
                at = f.start + f.size
            self.struct = struct.Struct(fmt + "x" * (frame.dlc - at))
        #: (index in start order, "frame.field") of the integer fields, whose raw values a
        #: cycle keeps (status words, counters)
        self.raw_keys = tuple((i, f"{frame.name}.{f.name}") for i, f in enumerate(fs) if f.type != "float32")

    def encode(self, values: Mapping[str, float]) -> tuple[bytes, list[str]]:
        """See :func:`encode`."""
        raws: list[float | int] = []
        clipped: list[str] = []
        for name, scale, offset, is_int, lo, hi in self._spec:
            v = float(values.get(name, offset))
            if not math.isfinite(v):
                raise CodecError(f"field {name}: non-finite value {v!r}")
            r = (v - offset) / scale
            if is_int:
                r = int(round(r))
                if r < lo or r > hi:
                    r = int(min(max(r, lo), hi))
                    clipped.append(name)
            raws.append(r)
        if self.struct is not None:
            return self.struct.pack(*raws), clipped
        buf = bytearray(self.frame.dlc)
        for f, r in zip(self.fields, raws):
            buf[f.start:f.start + f.size] = struct.pack(f.struct_code, r)
        return bytes(buf), clipped

    def decode(self, data: bytes | bytearray) -> dict[str, float]:
        """See :func:`decode`."""
        return self.decode_with_raw(data)[0]

    def decode_with_raw(self, data: bytes | bytearray) -> tuple[dict[str, float], tuple[int | float, ...]]:
        """The physical values and the raw values in start order (:attr:`raw_keys` names the
        integer ones)."""
        fr = self.frame
        if len(data) != fr.dlc:
            raise CodecError(f"frame {fr.name} (0x{fr.can_id:X}): DLC {len(data)}, the profile says {fr.dlc}")
        if self.struct is not None:
            raws = self.struct.unpack(data)
        else:
            raws = tuple(struct.unpack_from(f.struct_code, data, f.start)[0] for f in self.fields)
        return {name: r * scale + offset for (name, scale, offset, *_), r in zip(self._spec, raws)}, raws


def codec_of(frame: FrameSpec) -> FrameCodec:
    """The compiled codec of ``frame`` (built on first use and kept on the frame: a frozen
    spec's layout never changes)."""
    c = frame.__dict__.get("_codec")
    if c is None:
        c = FrameCodec(frame)
        object.__setattr__(frame, "_codec", c)
    return c


def encode(frame: FrameSpec, values: Mapping[str, float]) -> tuple[bytes, list[str]]:
    """Payload of ``frame`` from physical ``values`` (missing fields are 0); returns
    the bytes and the names of fields that had to be clipped to their type's range."""
    return codec_of(frame).encode(values)


def decode(frame: FrameSpec, data: bytes | bytearray) -> dict[str, float]:
    """Physical values of every field of ``frame`` from its payload."""
    return codec_of(frame).decode(data)


def decode_raw(frame: FrameSpec, data: bytes | bytearray, name: str) -> int:
    """The raw integer of one field (status words, counters)."""
    f = frame.field(name)
    if len(data) != frame.dlc:
        raise CodecError(f"frame {frame.name} (0x{frame.can_id:X}): DLC {len(data)}, the profile says {frame.dlc}")
    (raw,) = struct.unpack_from(f.struct_code, data, f.start)
    return int(raw)
