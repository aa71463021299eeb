"""Encoding and decoding of profile frames: SI values <-> CAN payload bytes.

``raw = round((physical - offset) / scale)`` for integer fields (saturated to the
type's range, counted as clipped), ``physical = raw * scale + offset`` back.
A payload of the wrong length raises :class:`CodecError` naming the frame."""

from __future__ import annotations

import math
import struct
from typing import Mapping

from .profile import FieldSpec, FrameSpec


class CodecError(ValueError):
    """A payload that does not fit its frame (names frame and what is wrong)."""


def encode_field(f: FieldSpec, value: float) -> tuple[bytes, bool]:
    """(bytes, clipped) of one field."""
    if not math.isfinite(value):
        raise CodecError(f"field {f.name}: non-finite value {value!r}")
    raw = (value - f.offset) / f.scale
    clipped = False
    if f.type != "float32":
        raw = int(round(raw))
        lo, hi = f.raw_range
        if raw < lo or raw > hi:
            raw, clipped = int(min(max(raw, lo), hi)), True
    return struct.pack(f.struct_code, raw), clipped


def encode(frame: FrameSpec, values: Mapping[str, float]) -> tuple[bytes, list[str]]:
    """Payload of ``frame`` from physical ``values`` (missing fields are 0); returns
    the bytes and the names of fields that had to be clipped to their type's range."""
    buf = bytearray(frame.dlc)
    clipped = []
    for f in frame.fields:
        b, c = encode_field(f, float(values.get(f.name, f.offset)))
        buf[f.start:f.start + f.size] = b
        if c:
            clipped.append(f.name)
    return bytes(buf), clipped


def decode(frame: FrameSpec, data: bytes | bytearray) -> dict[str, float]:
    """Physical values of every field of ``frame`` from its payload."""
    if len(data) != frame.dlc:
        raise CodecError(f"frame {frame.name} (0x{frame.can_id:X}): DLC {len(data)}, the profile says {frame.dlc}")
    out = {}
    for f in frame.fields:
        (raw,) = struct.unpack_from(f.struct_code, data, f.start)
        out[f.name] = raw * f.scale + f.offset
    return out


def decode_raw(frame: FrameSpec, data: bytes | bytearray, name: str) -> int:
    """The raw integer of one field (status words, counters)."""
    f = frame.field(name)
    if len(data) != frame.dlc:
        raise CodecError(f"frame {frame.name} (0x{frame.can_id:X}): DLC {len(data)}, the profile says {frame.dlc}")
    (raw,) = struct.unpack_from(f.struct_code, data, f.start)
    return int(raw)
