"""Run inside ``unshare -n`` (a network namespace with only loopback): the virtual
joint in a child process, the HAL's JointBus here, over python-can's udp_multicast.
Prints one JSON line with what happened (read by test_hal_across_processes.py)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import can
import numpy as np

from svea_control.core.config import config_dir, load_system, resolve_config
from svea_control.hal.joint_bus import Handshake, JointBus
from svea_control.hal.profile import load_profile
from svea_sim.plant import FJRPlant, PlantParams

GROUP, RATE = "239.74.163.2", 200.0


def main() -> int:
    dev = subprocess.Popen([sys.executable, "-m", "svea_sim.virtual_device", "--interface", "udp_multicast",
                            "--channel", GROUP, "--rate", str(RATE), "--q0", "-0.1"], stdout=subprocess.PIPE, text=True)
    out: dict = {}
    try:
        assert dev.stdout is not None
        out["device_started"] = dev.stdout.readline().strip()
        profile = load_profile(config_dir() / "can" / "dlr_bench.yaml")
        bus = can.Bus(interface="udp_multicast", channel=GROUP, receive_own_messages=False)
        jb = JointBus(bus, profile, silent_cycles=20)
        hs = Handshake(profile.handshake["enable"], jb, time.monotonic)
        for _ in range(100):
            jb.send_cycle(0.0, 0.002)
            hs.update(jb.receive_state(time.monotonic() + 0.02))
            if hs.done or hs.error:
                break
        out["enabled"], out["handshake_error"] = hs.done, hs.error
        system = load_system(resolve_config("table2_svea", "systems"))
        plant = FJRPlant(system.actuator, PlantParams.from_dict(system.plant, 1))
        x = plant.rest_state(np.array([-0.1]))
        sub = plant.substeps_for(1 / RATE)
        step = profile.frame("motor_torque_cmd").field("tau_m").scale
        err_q, got, prev = [], 0, 0.0
        jb.send_cycle(0.0, 0.002)
        jb.receive_state(time.monotonic() + 0.02)
        for k in range(200):
            tau = round(15.0 * np.sin(k / 20.0) / step) * step
            jb.send_cycle(None, 0.002)             # sync; the command goes out after the state
            s = jb.receive_state(time.monotonic() + 0.02)
            for _ in range(sub):
                x = plant.rk4(x, np.array([prev]), np.zeros(1), 1 / RATE / sub)
            if s is not None:
                got += 1
                err_q.append(abs(s.values["q"] - x[0, 0]))
            jb.send_command(tau, 0.002)
            prev = tau
            time.sleep(1 / RATE / 4)
        out.update(cycles=200, complete=got, max_dq=max(err_q) if err_q else None,
                   moved=float(abs(x[0, 0] + 0.1)), counts=jb.counts.as_dict())
        bus.shutdown()
    finally:
        dev.terminate()
        try:
            out["device_exit"] = dev.wait(5.0)
        except subprocess.TimeoutExpired:
            dev.kill()
            out["device_exit"] = None
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
