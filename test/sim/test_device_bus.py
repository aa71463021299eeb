"""The in-thread device bus: the virtual joint answers inside the host's send(), and the
HAL takes frames that are already queued even when it looks after its receive deadline."""

import time

from svea_control.core.config import config_dir, load_system, resolve_config
from svea_control.hal.joint_bus import Handshake, JointBus
from svea_control.hal.profile import load_profile
from svea_sim.device_bus import DeviceBus
from svea_sim.plant import PlantParams
from svea_sim.virtual_joint import VirtualJoint


def rig():
    profile = load_profile(config_dir() / "can" / "dlr_bench.yaml")
    system = load_system(resolve_config("table2_svea", "systems"))
    bus = DeviceBus("test")
    vj = VirtualJoint(bus.device_port, profile, system.actuator, PlantParams.from_dict(system.plant, 1), 3000.0,
                      q0=-0.1)
    bus.device = lambda m: (vj.handle(m), vj.heartbeat())
    return profile, bus, vj, JointBus(bus, profile, silent_cycles=20)


def test_every_cycle_is_complete_even_when_the_host_looks_late():
    profile, bus, vj, jb = rig()
    try:
        hs = Handshake(profile.handshake["enable"], jb, time.monotonic)
        got = 0
        for _ in range(50):
            jb.send_cycle(0.0, 1e-3)
            s = jb.receive_state(time.monotonic() - 1.0)   # the deadline passed long ago
            hs.update(s)
            got += s is not None
        assert got == 50 and jb.counts.late_frames == 0 and jb.counts.incomplete_cycles == 0
        assert hs.done and vj.enabled
        assert abs(s.values["q"] + 0.1) < 1e-5
    finally:
        bus.shutdown()
        bus.device_port.shutdown()


def test_a_silent_device_gives_no_state_and_the_deadline_is_kept():
    profile, bus, vj, jb = rig()
    try:
        vj.faults.silent = True
        jb.send_cycle(0.0, 1e-3)
        t0 = time.monotonic()
        assert jb.receive_state(t0 + 0.01) is None
        assert time.monotonic() - t0 >= 0.009
        assert jb.counts.incomplete_cycles == 1
    finally:
        bus.shutdown()
        bus.device_port.shutdown()
