"""The rig's CAN between processes (python-can interface ``unix_dgram``): frames arrive as
sent, classic and FD with their flags, in another process too, never back to the sender;
a full receiver makes send fail with ENOBUFS (the HAL's retry case); a classic bus
refuses FD frames; python-can finds the interface by name."""

from __future__ import annotations

import errno
import subprocess
import sys
import tempfile

import can
import pytest

from svea_sim.unix_bus import UnixDatagramBus


@pytest.fixture
def channel():
    with tempfile.TemporaryDirectory(prefix="svea-can-") as d:   # short: AF_UNIX paths are <= 107 bytes
        yield d


def test_frames_arrive_as_sent_and_not_at_the_sender(channel) -> None:
    a = can.Bus(interface="unix_dgram", channel=channel, fd=True)
    b = can.Bus(interface="unix_dgram", channel=channel, fd=True)
    try:
        assert isinstance(a, UnixDatagramBus) and a.protocol == can.CanProtocol.CAN_FD
        sent = [can.Message(arbitration_id=0x181, data=bytes(range(24)), is_fd=True, bitrate_switch=True),
                can.Message(arbitration_id=0x1ABCDEF0, data=b"\x01\x02", is_extended_id=True),
                can.Message(arbitration_id=0x7FF, data=bytes(64), is_fd=True, error_state_indicator=True),
                can.Message(arbitration_id=0x040, data=bytes(8), is_error_frame=True),
                can.Message(arbitration_id=0x080, data=b"")]
        for m in sent:
            a.send(m)
        got = [b.recv(timeout=1.0) for _ in sent]
        for m, g in zip(sent, got):
            assert g is not None and g.equals(m, timestamp_delta=None, check_channel=False), (m, g)
        assert a.recv(timeout=0.05) is None          # nothing came back to the sender
        assert b.recv(timeout=0.0) is None
    finally:
        a.shutdown()
        b.shutdown()


def test_a_frame_reaches_another_process(channel) -> None:
    code = ("import can, sys\n"
            "b = can.Bus(interface='unix_dgram', channel=sys.argv[1], fd=True)\n"
            "print('ready', flush=True)\n"
            "m = b.recv(timeout=10.0)\n"
            "b.send(can.Message(arbitration_id=m.arbitration_id + 1, data=bytes(m.data), is_fd=True))\n"
            "b.shutdown()\n")
    p = subprocess.Popen([sys.executable, "-c", code, channel], stdout=subprocess.PIPE, text=True)
    a = can.Bus(interface="unix_dgram", channel=channel, fd=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        a.send(can.Message(arbitration_id=0x101, data=bytes(range(8)), is_fd=True, bitrate_switch=True))
        r = a.recv(timeout=10.0)
        assert r is not None and r.arbitration_id == 0x102 and bytes(r.data) == bytes(range(8)) and r.is_fd
        assert p.wait(10.0) == 0
    finally:
        a.shutdown()
        if p.poll() is None:
            p.kill()
            p.wait()


def test_a_full_receiver_is_enobufs_and_a_classic_bus_refuses_fd(channel) -> None:
    a = UnixDatagramBus(channel)
    b = UnixDatagramBus(channel)
    try:
        with pytest.raises(can.CanOperationError) as exc:
            for _ in range(100_000):       # b never reads: its queue fills
                a.send(can.Message(arbitration_id=0x1, data=bytes(8)))
        assert exc.value.error_code == errno.ENOBUFS and "is full" in str(exc.value)
        with pytest.raises(can.CanOperationError, match="CAN FD frame on a classic unix_dgram bus"):
            a.send(can.Message(arbitration_id=0x1, data=bytes(12), is_fd=True))
    finally:
        a.shutdown()
        b.shutdown()


def test_a_full_receiver_is_enobufs_also_after_a_receive_with_a_timeout(channel) -> None:
    # the sender's own receive timeout must not turn a full peer queue into a wait and a
    # raw TimeoutError (which the HAL would not take as a CAN error)
    a = UnixDatagramBus(channel)
    b = UnixDatagramBus(channel)
    try:
        assert a.recv(timeout=0.05) is None          # the socket now carries a timeout
        with pytest.raises(can.CanOperationError) as exc:
            for _ in range(100_000):
                a.send(can.Message(arbitration_id=0x1, data=bytes(8)))
        assert exc.value.error_code == errno.ENOBUFS
    finally:
        a.shutdown()
        b.shutdown()


def test_a_peer_that_went_away_is_dropped(channel) -> None:
    a = UnixDatagramBus(channel)
    b = UnixDatagramBus(channel)
    a.send(can.Message(arbitration_id=0x1, data=b"\x00"))
    b.shutdown()                               # its socket file is gone
    a.send(can.Message(arbitration_id=0x2, data=b"\x00"))   # no error: dropped
    assert a._peers == []
    a.shutdown()


def test_a_path_too_long_for_af_unix_is_refused(tmp_path) -> None:
    long = tmp_path / ("x" * 120)
    with pytest.raises(can.CanInitializationError, match="longer than AF_UNIX allows"):
        UnixDatagramBus(str(long))
