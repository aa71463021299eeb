"""A python-can bus whose device answers inside ``send()``: the device code (e.g. the
virtual joint's :meth:`~svea_sim.virtual_joint.VirtualJoint.handle`) runs in the
sender's thread and its frames are queued for the host's ``recv()``.

It stands for a joint that answers a sync at once, as the test bench's module does
over SocketCAN, so that the host side of the HAL -- codec, cyclic exchange, handshake,
the controllers in its cycle -- can be timed at 3 kHz on a machine where a device in
another Python thread or process cannot answer within a 3 kHz receive window.
"""

from __future__ import annotations

import collections
import time
from typing import Callable

import can


class _DevicePort(can.BusABC):
    """The device's end: what it sends is queued for the host."""

    def __init__(self, rx: collections.deque, channel: str) -> None:
        super().__init__(channel=channel)
        self._rx = rx
        self.channel_info = f"device port of {channel}"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._rx.append(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return None, False   # the device is driven by handle(), it never reads


class DeviceBus(can.BusABC):
    """The host's end.  Set :attr:`device` (called with each frame the host sends);
    give :attr:`device_port` to the device as its bus."""

    def __init__(self, channel: str = "device-bus", **kwargs: object) -> None:
        super().__init__(channel=channel, **kwargs)
        self.channel_info = f"in-thread device bus {channel}"
        self._rx: collections.deque = collections.deque()
        self.device: Callable[[can.Message], None] | None = None
        self.device_port = _DevicePort(self._rx, channel)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.device is not None:
            self.device(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._rx:
            return self._rx.popleft(), False
        if timeout:   # a device that does not answer (silent, dropped frames): wait as a bus would
            time.sleep(timeout)
            if self._rx:
                return self._rx.popleft(), False
        return None, False

    def shutdown(self) -> None:
        self.device = None
        super().shutdown()
