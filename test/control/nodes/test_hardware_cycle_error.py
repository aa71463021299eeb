"""The hardware node when an error ends its cycle thread (a bug, or an interface raising
what the HAL does not expect): the joint must not hold the last command.  A real rclpy
node in this process (a Context of its own, the session's domain, loopback only) on
python-can's virtual bus, against the virtual joint of the dlr_bench profile."""

from __future__ import annotations

import os
import threading
import time

import can
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from svea_control.core.config import load_system, resolve_config
from svea_control.hal.profile import load_profile
from svea_sim.plant import PlantParams
from svea_sim.virtual_joint import VirtualJoint


class BrokenBus(can.BusABC):
    """The virtual bus, until :attr:`broken`: then every receive raises RuntimeError."""

    def __init__(self, channel: str) -> None:
        super().__init__(channel=channel)
        self.inner = can.Bus(interface="virtual", channel=channel)
        self.channel_info = f"broken {channel}"
        self.broken = False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None):
        if self.broken:
            raise RuntimeError("the interface broke")
        return self.inner.recv(timeout), False

    def shutdown(self) -> None:
        super().shutdown()
        self.inner.shutdown()


def wait(pred, timeout: float, what: str) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if pred():
            return
        time.sleep(0.01)
    pytest.fail(f"timed out waiting for {what}")


def test_an_error_that_ends_the_cycle_leaves_the_joint_disabled_at_zero_torque():
    from svea_control.nodes.hardware import HardwareNode

    channel = f"cycle-error-{os.getpid()}"
    system = load_system(resolve_config("table2_svea", "systems"))
    device_bus = can.Bus(interface="virtual", channel=channel)
    device = VirtualJoint(device_bus, load_profile(resolve_config("dlr_bench", "can")), system.actuator,
                          PlantParams.from_dict(system.plant, 1), 250.0)
    device.start()
    buses: list[BrokenBus] = []

    def factory(iface, ch, br):
        buses.append(BrokenBus(channel))
        return buses[-1]

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ["ROS_DOMAIN_ID"]), signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = HardwareNode(bus_factory=factory, context=ctx, parameter_overrides=[
            Parameter("rate_hz", value=250.0), Parameter("min_subscribers", value=0),
            Parameter("autostart", value=True), Parameter("silent_cycles", value=1000),
            Parameter("watchdog_cycles", value=100000), Parameter("max_command_age", value=1000)])
        wait(lambda: node.cycling.is_set() and node.joint.seen, 20.0, "the cycle to run")
        ok, msg = node._enable()
        assert ok, msg
        wait(lambda: device.enabled, 5.0, "the device to be enabled")
        stop = threading.Event()

        def feed() -> None:                              # 5 Nm answers every state, as a controller would
            while not stop.is_set():
                node.joint.answer(node.joint._last_ns, 5.0)
                time.sleep(0.0005)
        feeder = threading.Thread(target=feed, daemon=True)
        feeder.start()
        wait(lambda: device.tau_m_cmd == pytest.approx(5.0, abs=1e-3), 5.0, "the device to take 5 Nm")
        buses[0].broken = True
        wait(lambda: not device.enabled, 5.0, "the device to be disabled after the cycle stopped")
        stop.set()
        feeder.join()
        wait(lambda: device.tau_m_cmd == 0.0, 5.0, "a zero torque command")   # and nothing after it
        time.sleep(0.05)
        assert device.tau_m_cmd == 0.0
        assert node.fault.startswith("cycle stopped: RuntimeError('the interface broke')"), node.fault
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown(context=ctx)
        device.stop()
        device_bus.shutdown()
