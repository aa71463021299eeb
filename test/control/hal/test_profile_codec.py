"""CAN profiles: the shipped ones load; bad ones are refused with the frame and field
named; every field round-trips through the codec within half a scale step."""

from __future__ import annotations

import copy
import math

import pytest
import yaml

from svea_control.core.config import config_dir
from svea_control.hal.codec import CodecError, decode, encode
from svea_control.hal.profile import ProfileError, load_profile, profile_from_dict

PROFILES = ["dlr_bench", "cia402_cst"]


def raw(name: str) -> dict:
    return yaml.safe_load((config_dir() / "can" / f"{name}.yaml").read_text())


@pytest.mark.parametrize("name", PROFILES)
def test_shipped_profiles_load(name: str) -> None:
    p = load_profile(config_dir() / "can" / f"{name}.yaml")
    assert p.sync_frame is not None and p.sync_frame.can_id == 0x080
    dev = p.device_fields()
    assert {"q", "theta", "tau_j"} <= set(dev)
    assert p.handshake["enable"]


@pytest.mark.parametrize("name", PROFILES)
def test_every_field_round_trips(name: str) -> None:
    p = load_profile(config_dir() / "can" / f"{name}.yaml")
    for fr in p.frames:
        for f in fr.fields:
            lo, hi = f.raw_range
            for r in (lo, hi, 0, 1, -1 if lo < 0 else 2, int(0.37 * hi)):
                v = r * f.scale + f.offset
                data, clipped = encode(fr, {f.name: v})
                assert not clipped and len(data) == fr.dlc
                assert decode(fr, data)[f.name] == pytest.approx(v, abs=0.5 * abs(f.scale))
            if f.type != "float32":
                x = 0.123456789 * hi * f.scale
                assert abs(decode(fr, encode(fr, {f.name: x})[0])[f.name] - x) <= 0.5 * abs(f.scale) + 1e-12


def _by_hand(fr, values):
    """A frame's payload written field by field with struct, as the CAN profile reads."""
    import struct

    buf = bytearray(fr.dlc)
    for f in fr.fields:
        r = (values.get(f.name, f.offset) - f.offset) / f.scale
        if f.type != "float32":
            lo, hi = f.raw_range
            r = int(min(max(int(round(r)), lo), hi))
        code = ("<" if f.byte_order == "little" else ">") + {"int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
                                                             "int32": "i", "uint32": "I", "float32": "f"}[f.type]
        buf[f.start:f.start + struct.calcsize(code)] = struct.pack(code, r)
    return bytes(buf)


@pytest.mark.parametrize("name", PROFILES + ["dlr_bench_fd"])
def test_the_compiled_frame_codec_writes_what_the_fields_say_byte_for_byte(name: str) -> None:
    import random

    from svea_control.hal.codec import codec_of

    p = load_profile(config_dir() / "can" / f"{name}.yaml")
    rng = random.Random(5)
    for fr in p.frames:
        assert codec_of(fr).struct is not None   # the shipped frames pack in one call
        for _ in range(50):
            vals = {f.name: f.offset + f.scale * rng.uniform(*f.raw_range) * 1.2 for f in fr.fields}
            data, _ = encode(fr, vals)
            assert data == _by_hand(fr, vals), fr.name
            back = decode(fr, data)
            assert list(back) == [f.name for f in sorted(fr.fields, key=lambda f: f.start)]


def test_a_frame_of_mixed_byte_orders_is_coded_field_by_field() -> None:
    from svea_control.hal.codec import codec_of
    from svea_control.hal.profile import FieldSpec, FrameSpec

    fr = FrameSpec("mixed", 0x123, "device", "sync", 8,
                   (FieldSpec("a", 0, "int16", 0.01), FieldSpec("b", 2, "uint32", 1.0, byte_order="big"),
                    FieldSpec("c", 7, "int8", 2.0, -1.0)))
    assert codec_of(fr).struct is None
    vals = {"a": -3.21, "b": 70000.0, "c": 11.0}
    data, clipped = encode(fr, vals)
    assert data == _by_hand(fr, vals) and not clipped
    assert data[2:6] == (70000).to_bytes(4, "big")
    assert decode(fr, data) == pytest.approx(vals)
    big = FrameSpec("big", 0x124, "device", "sync", 4, (FieldSpec("b", 0, "uint16", byte_order="big"),))
    assert codec_of(big).struct is not None and encode(big, {"b": 258.0})[0] == bytes([1, 2, 0, 0])


def test_clipping_is_reported_and_bad_dlc_named() -> None:
    p = load_profile(config_dir() / "can" / "cia402_cst.yaml")
    fr = p.frame("rpdo1")
    data, clipped = encode(fr, {"tau_m": 1e6})
    assert clipped == ["tau_m"] and decode(fr, data)["tau_m"] == pytest.approx(32767 * 0.1)
    with pytest.raises(CodecError, match=r"frame rpdo1 \(0x201\): DLC 3, the profile says 4"):
        decode(fr, data[:3])
    with pytest.raises(CodecError, match="non-finite"):
        encode(fr, {"tau_m": math.nan})


def _bad(mutate, match: str) -> None:
    d = copy.deepcopy(raw("dlr_bench"))
    mutate(d)
    with pytest.raises(ProfileError, match=match):
        profile_from_dict(d, "bad.yaml")


def test_bad_profiles_name_frame_and_field() -> None:
    f = lambda d: d["frames"]  # noqa: E731
    _bad(lambda d: f(d)["link_state"]["fields"]["qdot"].update(start=2),
         r"bad.yaml: frame link_state, field qdot: byte 2 overlaps field q")
    _bad(lambda d: f(d)["link_state"].update(dlc=9), r"frame link_state.dlc: classic CAN frames carry 0..8 bytes")
    _bad(lambda d: f(d)["link_state"]["fields"]["qdot"].update(start=6),
         r"frame link_state, field qdot: bytes 6..9 run past the frame's DLC 8")
    _bad(lambda d: f(d)["joint_torque"]["fields"]["tau_j"].update(scale=0.0), r"field tau_j.scale: must not be 0")
    _bad(lambda d: f(d)["joint_torque"]["fields"]["tau_j"].update(scale=float("nan")), r"tau_j.scale: must be finite")
    _bad(lambda d: f(d)["joint_torque"]["fields"]["tau_j"].update(type="int64"), r"field tau_j: type must be one of")
    _bad(lambda d: f(d)["link_state"].update(id=0x181), r"frame link_state.id: 0x181 is already used by frame motor_state")
    _bad(lambda d: f(d)["link_state"].update(id=0x800), r"frame link_state.id: must be in \[0, 2047\]")
    _bad(lambda d: f(d)["link_state"].update(trigger="sometimes"), r"frame link_state.trigger: expected one of")
    _bad(lambda d: f(d)["link_state"].update(trigger="event"), r"frame link_state: carries state field q but is not")
    _bad(lambda d: f(d)["motor_torque_cmd"]["fields"].pop("tau_m"), r"no host frame carries field 'tau_m'")
    _bad(lambda d: f(d)["link_state"]["fields"].pop("q"), r"no device frame carries field 'q'")
    _bad(lambda d: d["handshake"]["enable"][0].update(expect={"joint_torque.nope": 2}),
         r"handshake.enable\[0\].expect: joint_torque.nope: frame joint_torque has no field 'nope'")
    _bad(lambda d: d["handshake"]["enable"][0].update(set={"joint_torque.status": 1}),
         r"joint_torque.status: frame joint_torque is sent by the device, expected the host")
    _bad(lambda d: d.pop("handshake"), r"handshake: missing the enable sequence")
    _bad(lambda d: f(d)["heartbeat"].update(period_ms=0), r"frame heartbeat.period_ms: a periodic frame needs")


def test_unreadable_file(tmp_path) -> None:
    with pytest.raises(ProfileError, match="No such file"):
        load_profile(tmp_path / "nope.yaml")
    (tmp_path / "x.yaml").write_text("frames: [1, 2\n")
    with pytest.raises(ProfileError, match="not valid YAML"):
        load_profile(tmp_path / "x.yaml")
