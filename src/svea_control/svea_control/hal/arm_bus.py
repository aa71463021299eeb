"""Several joints on one python-can bus: a port per joint, and the shared frames sent once.

Each joint's :class:`~.joint_bus.JointBus` runs on its own :class:`JointPort`, a python-can
bus that receives only the frames of that joint's IDs; :class:`ArmBus` reads the one real
bus and hands each frame to the port of the joint whose profile has its ID (error frames to
every port: the bus state is everyone's; shared and unknown IDs to the first joint's, which
counts them).  A joint's shared frames (:attr:`~.profile.FrameSpec.shared`) come to
:meth:`ArmBus.shared` instead of the bus: a field-less one (the sync) goes out the first
time a joint hands it in each cycle, one with fields (a broadcast command) is merged, each
joint's per-joint fields from that joint's frame and the common ones (the counter) from the
first joint's, and goes out at :meth:`ArmBus.flush`.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Sequence

import can

from .codec import encode
from .profile import CanProfile, FrameSpec, check_bus


class JointPort(can.BusABC):
    """Joint ``index``'s view of the arm's bus: sends go to the bus, receives are its own frames."""

    def __init__(self, arm: "ArmBus", index: int) -> None:
        super().__init__(channel=f"{arm.bus.channel_info}#{index}")
        self.arm, self.index = arm, index
        self.queue: collections.deque[can.Message] = collections.deque()
        self.channel_info = f"joint {index} of {arm.bus.channel_info}"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        with self.arm.tx:
            self.arm.bus.send(msg, timeout=timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.arm.recv_for(self.index, timeout), False

    def shutdown(self) -> None:
        """Closes the port only: the arm owns the bus."""
        super().shutdown()


class ArmBus:
    """The real ``bus`` shared by joints whose profiles (each at its node) are ``profiles``
    (see the module docstring); refuses profiles whose frames collide
    (:func:`~.profile.check_bus`)."""

    def __init__(self, bus: can.BusABC, profiles: Sequence[CanProfile], joints: Sequence[str]) -> None:
        check_bus(profiles, joints)
        self.bus, self.profiles = bus, tuple(profiles)
        self.tx = threading.RLock()
        self.ports = [JointPort(self, i) for i in range(len(profiles))]
        self._owner: dict[int, int] = {}
        for i, p in enumerate(profiles):
            for f in p.frames:
                if not f.shared:
                    self._owner[f.can_id] = i
        self._sent: set[str] = set()
        self._pending: dict[str, dict[int, tuple[FrameSpec, dict[str, float]]]] = {}
        self.frames_tx = 0

    def begin_cycle(self) -> None:
        """A new cycle: each field-less shared frame goes out again once."""
        self._sent.clear()

    def shared(self, index: int, fr: FrameSpec, values: dict[str, float]) -> bool:
        """Joint ``index`` hands in its shared frame ``fr`` (see the module docstring)."""
        with self.tx:
            if not fr.fields:
                if fr.name in self._sent:
                    return True
                self._sent.add(fr.name)
                return self._send(can.Message(arbitration_id=fr.can_id, data=b"", is_extended_id=fr.extended,
                                              dlc=0, is_fd=fr.fd, bitrate_switch=fr.brs))
            self._pending.setdefault(fr.name, {})[index] = (fr, dict(values))
            return True

    def flush(self) -> bool:
        """Send the merged shared frames handed in since the last flush."""
        with self.tx:
            ok = True
            for parts in self._pending.values():
                first, vals0 = parts[min(parts)]
                out = bytearray(encode(first, vals0)[0])   # the common fields, and the first joint's own
                for fr, vals in parts.values():
                    mine = encode(fr, vals)[0]
                    for x in fr.fields:
                        if x.stride:
                            out[x.start:x.start + x.size] = mine[x.start:x.start + x.size]
                ok &= self._send(can.Message(arbitration_id=first.can_id, data=bytes(out),
                                             is_extended_id=first.extended, dlc=first.dlc, is_fd=first.fd,
                                             bitrate_switch=first.brs))
            self._pending.clear()
            return ok

    def _send(self, msg: can.Message) -> bool:
        try:
            self.bus.send(msg, timeout=0.001)
        except (can.CanError, OSError):
            return False
        self.frames_tx += 1
        return True

    def recv_for(self, index: int, timeout: float | None) -> can.Message | None:
        """The next frame for joint ``index``, reading the bus (and queueing the other
        joints' frames) until one comes or ``timeout`` passes."""
        q = self.ports[index].queue
        if q:
            return q.popleft()
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            msg = self.bus.recv(timeout=left)
            if msg is None:
                return None
            self._dispatch(msg)
            if q:
                return q.popleft()

    def _dispatch(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            for p in self.ports:
                p.queue.append(msg)
            return
        self.ports[self._owner.get(msg.arbitration_id, 0)].queue.append(msg)

    def shutdown(self) -> None:
        """Close every port and the bus."""
        for p in self.ports:
            p.shutdown()
        self.bus.shutdown()
