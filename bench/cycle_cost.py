#!/usr/bin/env python3
"""What one control cycle costs in Python at N = 1, part by part, measured in one process
with no DDS peer: the plant (read + write), the controller chain (signal chain, (6), the
torque law), the passivity observer, the joint host's own work (command rule, watchdog,
counters, latency statistics), the flight recorder's append, and the four publishes of
the composed cycle; against references in the same run:

* ``two_chains`` -- each controller with a full signal chain of its own (what two
  separate controller nodes computed per cycle): the baseline for the shared chain;
* ``plant_numpy_us`` -- the same plant integrated with RK4 on numpy arrays (the array
  right-hand side, FJRPlant.derivative): the baseline for the float kernel;
* ``numpy_op`` -- one numpy add on 1-element arrays: the machine's per-operation floor.

``observer_us`` is what the online passivity observer (core/observer.py, reaction warn)
adds to the chain per cycle, measured as the chain with it minus the chain without;
``array_chain_with_observer_us`` is the same chain on one-element arrays
(``ControllerChain(..., scalar=False)``): the baseline for the chain in floats;
``host_us`` what JointHost.step adds to the plant and the chain. ``composed_3khz`` sums
the parts of one 3 kHz composed cycle with the publishes at the default publish_rate_hz
(1 kHz: every third cycle) and gives it as a share of the 333 us period.

    python bench/cycle_cost.py [--cycles 20000] [--json bench/results/cycle_cost.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
LAWS = (("table2_svea", "sim_svea_tc_df"), ("table2_sea", "sim_sea_tc_df_kd20"), ("table2_svea", "svea_tc_vs"))


def best_of(fn, reps: int = 5) -> float:
    best = float("inf")
    for _ in range(reps):
        best = min(best, fn())
    return best


def chain_for(system: str, controller: str, split: bool, observer: bool = False, scalar: bool | None = None):
    """The chain of the composed cycle, or (``split``) the per-node baseline: a signal
    chain per controller, each computing every signal (as two separate nodes did);
    ``observer``: with the torque node's passivity observer in the torque stage;
    ``scalar=False``: on one-element arrays (the baseline for the chain in floats)."""
    from svea_control.core.observer import PassivityObserver
    from svea_control.runtime import ControllerChain, ImpedanceStage, SignalFrontEnd, TorqueStage
    from svea_sim.runner import load_setup

    s = load_setup(system, controller, "main")
    sim = s.simulation()
    sp = sim.signal
    obs = PassivityObserver(1, sp.dt) if observer else None
    ch = ControllerChain(ImpedanceStage(sim.impedance), sp, TorqueStage(sim.torque, sp.dt, observer=obs), sp,
                         s.scenario.q_d_ns, 1, scalar=scalar)
    if split:
        ch.front = SignalFrontEnd(sp, 1, scalar=ch.scalar)
        ch.front_imp = SignalFrontEnd(sp, 1, scalar=ch.scalar)
    return s, sim, ch


def readings(n: int):
    from svea_control.runtime import JointReading
    z = np.zeros(1)
    return [JointReading(k, k * 333333, np.array([1e-4 * np.sin(k * 1e-3)]), z, np.array([0.1]), np.array([1e-4]),
                         z, z) for k in range(n)]


def per_cycle(fn, items) -> float:
    t0 = time.perf_counter()
    for it in items:
        fn(it)
    return (time.perf_counter() - t0) / len(items)


class NumpyJoint:
    """The baseline plant: RK4 on the array right-hand side (FJRPlant.derivative), numpy
    state, the same read (quantised q, theta, tau_j)."""

    def __init__(self, plant, T: float, substeps: int, q0) -> None:
        self.plant, self.h, self.m = plant, T / substeps, substeps
        self.x = plant.rest_state(q0)
        self.k = 0
        self.tau_m = np.zeros(plant.n)

    def read(self):
        from svea_control.core.signals import quantize
        from svea_control.runtime import JointReading
        x = self.x
        return JointReading(self.k, self.k, quantize(x[0], 4.8e-6), x[1].copy(), quantize(self.plant.tau_j(x), 1e-3),
                            quantize(x[2], 4.8e-6), x[3].copy(), self.tau_m.copy())

    def write(self, tau_m) -> None:
        p, h, z = self.plant, self.h, np.zeros(self.plant.n)
        self.tau_m = np.minimum(np.maximum(tau_m, -p.actuator.tau_m_max), p.actuator.tau_m_max)
        x = self.x
        for _ in range(self.m):
            k1 = p.derivative(x, self.tau_m, z)
            k2 = p.derivative(x + 0.5 * h * k1, self.tau_m, z)
            k3 = p.derivative(x + 0.5 * h * k2, self.tau_m, z)
            k4 = p.derivative(x + h * k3, self.tau_m, z)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self.x = x
        self.k += 1


class FixedJoint:
    """A joint that costs nothing: prebuilt readings, writes dropped (isolates the host)."""

    def __init__(self, readings, rate_hz: float) -> None:
        self.readings, self.rate_hz, self.n = readings, rate_hz, 1
        self.k, self.finished = 0, False

    def prepare(self, t_tick, fallback) -> None:
        pass

    def read(self):
        r = self.readings[self.k % len(self.readings)]
        self.k += 1
        return r

    def write(self, tau_m) -> None:
        pass

    def skip(self, m: int) -> None:
        self.k += m


class FixedSource:
    """A command source that costs nothing: one prebuilt chain output."""

    def __init__(self, out) -> None:
        self.out = out

    def update(self, r):
        return self.out


def host_costs(n: int) -> tuple[float, float]:
    """(JointHost.step's own cost: the command rule, the watchdog, the counters and the
    latency statistics, around a joint and a source that cost nothing; the flight
    recorder's append) per cycle."""
    import tempfile

    from svea_control.core import JointEstimate
    from svea_control.recording.flight import FlightRecorder, FlightTopics
    from svea_control.recording.writer import McapRunWriter
    from svea_control.runtime import ChainOutput, CommandGate, JointHost, Lockstep

    z = np.zeros(1)
    rs = readings(1000)
    out = ChainOutput(JointEstimate(z, z, z, z, z, z, z), z, z, z, np.array([0.5]))
    gate = CommandGate(1, np.array([100.0]), 3000.0, 2, 100)
    host = JointHost(FixedJoint(rs, 3000.0), gate, Lockstep(), FixedSource(out), on_cycle=lambda res: None)
    t_host = best_of(lambda: per_cycle(lambda _: host.step(), range(n)))
    with tempfile.TemporaryDirectory() as d:
        rec = FlightRecorder(McapRunWriter(Path(d) / "run"), ["joint1"], FlightTopics("/a", "/b", "/c"),
                             capacity=6 * n + 10)
        res = host.step()
        t_ring = best_of(lambda: per_cycle(lambda _: rec.record(res, 0, None), range(n)))
        rec.close()
    return t_host, t_ring


def publishes_cost(n: int) -> float:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from svea_msgs_py import qos
    from svea_msgs_py.convert import JointStateWriter

    rclpy.init()
    node = Node("cycle_cost")
    pubs = [node.create_publisher(JointState, t, qos.CONTROL_PUB) for t in ("a", "b", "c", "d")]
    ws = [JointStateWriter(["j1"]) for _ in pubs]
    x = np.array([0.1])

    def one(k: int) -> None:
        pubs[0].publish(ws[0].fill(k, x, x, x))
        pubs[1].publish(ws[1].fill(k, x, x, x))
        pubs[2].publish(ws[2].fill(k, x, x, x))
        pubs[3].publish(ws[3].fill(k, effort=x))
    try:
        return best_of(lambda: per_cycle(one, range(n)))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cycles", type=int, default=20000)
    ap.add_argument("--json", default=str(HERE / "results" / "cycle_cost.json"))
    a = ap.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    os.environ["ROS_DOMAIN_ID"] = str(30 + os.getpid() % 30)
    rs = readings(a.cycles)
    u, v = np.array([1.0]), np.array([2.0])
    floor = best_of(lambda: per_cycle(lambda _: u + v, range(a.cycles)))
    rows = []
    for system, ctl in LAWS:
        _, _, shared = chain_for(system, ctl, split=False)
        _, _, split = chain_for(system, ctl, split=True)
        _, _, with_obs = chain_for(system, ctl, split=False, observer=True)
        _, _, arrays = chain_for(system, ctl, split=False, observer=True, scalar=False)
        t_shared = best_of(lambda: per_cycle(shared.update, rs))
        t_split = best_of(lambda: per_cycle(split.update, rs))
        t_obs = best_of(lambda: per_cycle(with_obs.update, rs))
        t_arr = best_of(lambda: per_cycle(arrays.update, rs))
        rows.append({"controller": ctl, "chain_us": t_shared * 1e6, "two_chains_us": t_split * 1e6,
                     "ratio_to_two_chains": t_shared / t_split, "numpy_ops_equivalent": t_shared / floor,
                     "chain_with_observer_us": t_obs * 1e6, "observer_us": (t_obs - t_shared) * 1e6,
                     "observer_numpy_ops": (t_obs - t_shared) / floor,
                     "array_chain_with_observer_us": t_arr * 1e6, "ratio_to_array_chain": t_obs / t_arr})
    s, sim, _ = chain_for(*LAWS[0], split=False)
    from svea_sim.joint import SimulatedJoint
    j = SimulatedJoint(sim.plant, sim.signal.rate_hz, s.scenario.q0, encoder_resolution=4.8e-6,
                       tau_j_resolution=1e-3)
    tau = np.array([0.5])
    t_plant = best_of(lambda: per_cycle(lambda _: (j.read(), j.write(tau)), range(a.cycles // 4)))
    nj = NumpyJoint(sim.plant, j.T, j.substeps, s.scenario.q0)
    t_plant_np = best_of(lambda: per_cycle(lambda _: (nj.read(), nj.write(tau)), range(a.cycles // 8)))
    t_host, t_ring = host_costs(a.cycles // 4)
    t_pub = publishes_cost(a.cycles)
    chain0 = rows[0]["chain_with_observer_us"]
    every = 3   # publish_decimation(3000, 1000)
    composed = t_plant * 1e6 + chain0 + t_host * 1e6 + t_ring * 1e6 + t_pub * 1e6 / every
    res = {"benchmark": "cycle_cost", "command": "python bench/cycle_cost.py" + (f" --cycles {a.cycles}"),
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version(),
                       "numpy": np.__version__},
           "numpy_op_us": floor * 1e6, "chains": rows, "publishes_4_us": t_pub * 1e6,
           "plant_read_write_us": t_plant * 1e6, "plant_numpy_us": t_plant_np * 1e6,
           "plant_ratio_to_numpy": t_plant / t_plant_np, "plant_numpy_ops": t_plant / floor, "substeps": j.substeps,
           "host_us": t_host * 1e6, "flight_append_us": t_ring * 1e6,
           "composed_3khz": {"cycle_us": composed, "share_of_period": composed * 1e-6 * 3000.0,
                             "publish_every": every, "controller": rows[0]["controller"]},
           "controllers_and_publishes_us": {r["controller"]: r["chain_us"] + t_pub * 1e6 for r in rows}}
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    print(f"numpy op floor {floor * 1e6:.2f} us; 4 publishes {t_pub * 1e6:.1f} us; plant read+write "
          f"{t_plant * 1e6:.1f} us ({j.substeps} RK4 sub-steps; = {t_plant / floor:.0f} numpy ops; RK4 on numpy "
          f"{t_plant_np * 1e6:.1f} us, ratio {t_plant / t_plant_np:.2f}); host {t_host * 1e6:.1f} us; flight "
          f"recorder append {t_ring * 1e6:.2f} us")
    print(f"composed 3 kHz cycle ({rows[0]['controller']}, observer on, publishes every {every}rd cycle): "
          f"{composed:.1f} us = {100 * composed * 3e-3:.0f} % of the period")
    for r in rows:
        print(f"{r['controller']:22s} chain {r['chain_us']:5.1f} us  two chains {r['two_chains_us']:5.1f} us  "
              f"ratio {r['ratio_to_two_chains']:.2f}  = {r['numpy_ops_equivalent']:.0f} numpy ops; "
              f"with the publishes {r['chain_us'] + t_pub * 1e6:.1f} us; the observer adds "
              f"{r['observer_us']:.1f} us ({r['observer_numpy_ops']:.0f} numpy ops); with it "
              f"{r['chain_with_observer_us']:.1f} us against {r['array_chain_with_observer_us']:.1f} us on "
              f"arrays (ratio {r['ratio_to_array_chain']:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
