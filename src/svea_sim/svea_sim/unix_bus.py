"""A python-can bus over Unix datagram sockets (interface ``unix_dgram``): the test rig's
CAN between the hardware node and a virtual joint in another process.

Each bus binds a socket in the channel's directory; a frame sent goes to every other
socket there (not back to its sender), laid out as SocketCAN's ``struct can_frame`` (16
bytes) or ``struct canfd_frame`` (72 bytes): the identifier with the EFF/RTR/ERR flags, the
length, the FD flags (BRS, ESI) and the payload.  One system call per frame each way and no
serialisation library, so the rig's CAN I/O costs about what SocketCAN's does on the robot
(udp_multicast selects, packs with msgpack and echoes every frame to its sender), and the
traffic never leaves the machine: no network at all, so no namespace is needed.

A receiver whose queue is full makes ``send`` fail with ENOBUFS at once, as a full SocketCAN
transmit queue does (the HAL retries within its cycle budget).  A peer that appears later is
found within ``PEER_REFRESH_S``; one that went away is dropped.
"""

from __future__ import annotations

import errno
import itertools
import os
import socket
import struct
import time
from pathlib import Path
from typing import Any

import can

CAN_EFF_FLAG = 0x80000000
CAN_RTR_FLAG = 0x40000000
CAN_ERR_FLAG = 0x20000000
CAN_EFF_MASK = 0x1FFFFFFF
CANFD_BRS = 0x01
CANFD_ESI = 0x02
CANFD_FDF = 0x04
CAN_FRAME = struct.Struct("=IBBBB8s")      # can_id, len, pad, res0, len8_dlc, data
CANFD_FRAME = struct.Struct("=IBBBB64s")   # can_id, len, flags, res0, res1, data
PEER_REFRESH_S = 0.2
_ids = itertools.count()


class UnixDatagramBus(can.BusABC):
    """Frames to every other bus of ``channel`` (a directory; created if missing).

    :param fd: the bus carries CAN FD frames (a classic bus refuses to send them).
    Other python-can options (``bitrate``, ``data_bitrate``) are accepted and ignored: the
    rig has no bit timing."""

    def __init__(self, channel: Any, fd: bool = False, receive_own_messages: bool = False, **kwargs: Any) -> None:
        self.dir = Path(str(channel))
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = str(self.dir / f"{os.getpid()}-{next(_ids)}.sock")
        if len(self.path.encode()) > 107:
            raise can.CanInitializationError(f"unix_dgram channel {channel}: socket path {self.path!r} is longer than "
                                             "AF_UNIX allows (107 bytes); use a shorter directory")
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        try:
            self.sock.bind(self.path)
        except OSError as exc:
            self.sock.close()
            raise can.CanInitializationError(f"unix_dgram channel {channel}: {exc.strerror}") from exc
        # frames go out on a socket of their own that never blocks: the bound one carries the
        # receive timeout, with which a full peer queue would wait and raise a timeout
        self._tx = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._tx.setblocking(False)
        self._own = receive_own_messages
        self._peers: list[str] = []   # every socket a frame goes to (its own with receive_own_messages)
        self._peers_at = -1.0
        self._timeout: float | None = -1.0
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        self.channel_info = f"unix_dgram {channel}"
        super().__init__(channel=channel, **{k: v for k, v in kwargs.items() if k not in ("bitrate", "data_bitrate")})

    # -- peers ----------------------------------------------------------------------------------
    def _refresh(self, now: float) -> None:
        try:
            names = os.listdir(self.dir)
        except OSError:
            names = []
        own = os.path.basename(self.path)
        self._peers = [str(self.dir / n) for n in names if n.endswith(".sock") and n != own] + \
            ([self.path] if self._own else [])
        self._peers_at = now

    # -- frames ---------------------------------------------------------------------------------
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.is_fd and self._can_protocol is not can.CanProtocol.CAN_FD:
            raise can.CanOperationError("a CAN FD frame on a classic unix_dgram bus (open it with fd=True)")
        can_id = msg.arbitration_id | (CAN_EFF_FLAG if msg.is_extended_id else 0) | \
            (CAN_RTR_FLAG if msg.is_remote_frame else 0) | (CAN_ERR_FLAG if msg.is_error_frame else 0)
        data = bytes(msg.data)
        if msg.is_fd:
            flags = CANFD_FDF | (CANFD_BRS if msg.bitrate_switch else 0) | (CANFD_ESI if msg.error_state_indicator else 0)
            buf = CANFD_FRAME.pack(can_id, len(data), flags, 0, 0, data)
        else:
            buf = CAN_FRAME.pack(can_id, len(data), 0, 0, 0, data)
        now = time.monotonic()
        if now - self._peers_at > PEER_REFRESH_S:
            self._refresh(now)
        gone = False
        for p in self._peers:
            try:
                self._tx.sendto(buf, p)
            except (FileNotFoundError, ConnectionRefusedError):
                gone = True
            except BlockingIOError as exc:
                raise can.CanOperationError(f"unix_dgram: the queue of {p} is full", error_code=errno.ENOBUFS) from exc
            except OSError as exc:
                raise can.CanOperationError(f"unix_dgram send to {p}: {exc.strerror or exc}",
                                            error_code=exc.errno) from exc
        if gone:
            self._refresh(now)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if timeout != self._timeout:
            self.sock.settimeout(timeout)
            self._timeout = timeout
        try:
            raw = self.sock.recv(CANFD_FRAME.size)
        except (socket.timeout, BlockingIOError):
            return None, False
        except OSError as exc:
            raise can.CanOperationError(f"unix_dgram receive: {exc.strerror}", error_code=exc.errno) from exc
        fd = len(raw) == CANFD_FRAME.size
        if not fd and len(raw) != CAN_FRAME.size:
            raise can.CanOperationError(f"unix_dgram: a datagram of {len(raw)} bytes is not a CAN frame")
        can_id, n, flags, _, _, data = (CANFD_FRAME if fd else CAN_FRAME).unpack(raw)
        ext = bool(can_id & CAN_EFF_FLAG)
        msg = can.Message(timestamp=time.time(), arbitration_id=can_id & (CAN_EFF_MASK if ext else 0x7FF),
                          is_extended_id=ext, is_remote_frame=bool(can_id & CAN_RTR_FLAG),
                          is_error_frame=bool(can_id & CAN_ERR_FLAG), is_fd=fd,
                          bitrate_switch=fd and bool(flags & CANFD_BRS),
                          error_state_indicator=fd and bool(flags & CANFD_ESI), dlc=n, data=data[:n],
                          channel=self.channel_info, is_rx=True, check=False)
        return msg, False

    def shutdown(self) -> None:
        super().shutdown()
        self.sock.close()
        self._tx.close()
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass
