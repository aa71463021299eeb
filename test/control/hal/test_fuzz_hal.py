"""Fuzzing the CAN receive path with hypothesis (derandomized: the same examples every
run): random IDs, DLCs, payloads, error frames, orderings and bursts on python-can's
virtual bus.  No exception escapes, every frame is accounted for in exactly one
counter, and nothing non-finite or above the limit is ever commanded."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from svea_control.core.config import config_dir
from svea_control.hal.can_joint import CanJoint
from svea_control.hal.codec import CodecError, decode, encode
from svea_control.hal.joint_bus import JointBus
from svea_control.hal.profile import load_profile

PROFILE = load_profile(config_dir() / "can" / "dlr_bench.yaml")
KNOWN = sorted(PROFILE.by_id())
FUZZ = settings(derandomize=True, deadline=None, max_examples=150,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

frames = st.lists(st.tuples(
    st.one_of(st.sampled_from(KNOWN), st.integers(0, 0x7FF)),      # profile IDs and any other
    st.binary(min_size=0, max_size=8),                             # any DLC, any payload
    st.sampled_from([False] * 7 + [True]),                         # now and then an error frame
), min_size=0, max_size=40)


@pytest.fixture(scope="module")
def buses():
    dev = can.Bus(interface="virtual", channel="fuzz-hal")
    host = can.Bus(interface="virtual", channel="fuzz-hal")
    yield dev, host
    dev.shutdown()
    host.shutdown()


@FUZZ
@given(burst=frames)
def test_every_frame_is_counted_once_and_nothing_raises(buses, burst) -> None:
    dev, host = buses
    jb = JointBus(host, PROFILE, silent_cycles=3)
    jb.drain()
    jb.counts = type(jb.counts)()
    for can_id, data, is_error in burst:
        dev.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False, is_error_frame=is_error))
    jb.drain()
    c = jb.counts
    accounted = c.frames_rx + c.unknown_id + c.bad_dlc + c.from_host_side + c.error_frames
    assert accounted == len(burst), c.as_dict()
    expected_unknown = sum(1 for i, _, e in burst if not e and i not in PROFILE.by_id())
    assert c.unknown_id == expected_unknown


@FUZZ
@given(data=st.binary(min_size=0, max_size=12), name=st.sampled_from([f.name for f in PROFILE.frames]))
def test_the_codec_decodes_or_raises_codec_error(data, name) -> None:
    fr = PROFILE.frame(name)
    try:
        vals = decode(fr, data)
    except CodecError as exc:
        assert len(data) != fr.dlc and fr.name in str(exc)
        return
    assert len(data) == fr.dlc
    # a decoded payload encodes back to the same bytes (every field covers its own bytes)
    if all(f.type != "float32" for f in fr.fields):
        out, clipped = encode(fr, vals)
        assert not clipped
        covered = set()
        for f in fr.fields:
            covered.update(range(f.start, f.start + f.size))
        assert all(out[i] == data[i] for i in covered)


finite = st.floats(allow_nan=False, allow_infinity=False, width=32)
values = st.one_of(finite, st.floats(width=32), st.just(math.nan), st.just(math.inf), st.floats(-1e30, 1e30))


@FUZZ
@given(states=st.lists(st.fixed_dictionaries({"theta": values, "thetadot": values, "q": values, "qdot": values,
                                               "tau_j": values, "status": st.integers(0, 3),
                                               "fault": st.integers(0, 0xFFFF)}), min_size=1, max_size=6),
       commands=st.lists(st.one_of(finite, st.just(math.nan), st.just(-math.inf), st.floats(-1e9, 1e9)),
                         min_size=6, max_size=6))
def test_random_states_never_lead_to_a_bad_command(buses, states, commands) -> None:
    """Each state frame set is what a broken joint might send; the joint interface either
    refuses it (None, counted) or returns finite values, and every command it sends is
    finite and within tau_m_max."""
    dev, host = buses
    jb = JointBus(host, PROFILE, silent_cycles=3)
    joint = CanJoint(jb, 1000.0, 20.0, 400.0, lockstep_timeout=0.0)
    joint.enabled = True
    sent: list[float] = []
    cmd = PROFILE.frame("motor_torque_cmd")
    for s, tau in zip(states, commands):
        jb.drain()
        for name, fields in (("motor_state", ("theta", "thetadot")), ("link_state", ("q", "qdot")),
                             ("joint_torque", ("tau_j", "status", "fault"))):
            fr = PROFILE.frame(name)
            try:
                data, _ = encode(fr, {k: s[k] for k in fields})
            except CodecError:
                continue    # a value the frame cannot carry is never sent
            dev.send(can.Message(arbitration_id=fr.can_id, data=data, is_extended_id=False))
        r = joint.read()
        if r is not None:
            assert all(np.all(np.isfinite(a)) for a in (r.q, r.qdot, r.tau_j, r.theta, r.thetadot, r.tau_m))
        joint.write(np.array([tau]))
        while (m := dev.recv(timeout=0.0)) is not None:
            if m.arbitration_id == cmd.can_id:
                sent.append(decode(cmd, bytes(m.data))["tau_m"])
    assert all(math.isfinite(t) and abs(t) <= 20.0 + 1e-9 for t in sent), sent
