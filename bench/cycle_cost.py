#!/usr/bin/env python3
"""What one control cycle costs in Python at N = 1: the controller chain (signal chain,
(6), the torque law), the four publishes of the composed cycle, and the plant's RK4,
measured in one process with no DDS peer, against two references in the same run:

* ``two_chains`` -- each controller with a full signal chain of its own (what two
  separate controller nodes computed per cycle): the baseline for the shared chain;
* ``numpy_op`` -- one numpy add on 1-element arrays: the machine's per-operation floor.

``observer_us`` is what the online passivity observer (core/observer.py, reaction warn)
adds to the chain per cycle, measured as the chain with it minus the chain without.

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


def chain_for(system: str, controller: str, split: bool, observer: bool = False):
    """The chain of the composed cycle, or (``split``) the per-node baseline: a signal
    chain per controller, each computing every signal (as two separate nodes did);
    ``observer``: with the torque node's passivity observer in the torque stage."""
    from svea_control.core.observer import PassivityObserver
    from svea_control.runtime import ControllerChain, ImpedanceStage, SignalFrontEnd, TorqueStage
    from svea_sim.runner import load_setup

    s = load_setup(system, controller, "main")
    sim = s.simulation()
    sp = sim.signal
    obs = PassivityObserver(1, sp.dt) if observer else None
    ch = ControllerChain(ImpedanceStage(sim.impedance), sp, TorqueStage(sim.torque, sp.dt, observer=obs), sp,
                         s.scenario.q_d_ns, 1)
    if split:
        ch.front = SignalFrontEnd(sp, 1)
        ch.front_imp = SignalFrontEnd(sp, 1)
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
        t_shared = best_of(lambda: per_cycle(shared.update, rs))
        t_split = best_of(lambda: per_cycle(split.update, rs))
        t_obs = best_of(lambda: per_cycle(with_obs.update, rs))
        rows.append({"controller": ctl, "chain_us": t_shared * 1e6, "two_chains_us": t_split * 1e6,
                     "ratio_to_two_chains": t_shared / t_split, "numpy_ops_equivalent": t_shared / floor,
                     "chain_with_observer_us": t_obs * 1e6, "observer_us": (t_obs - t_shared) * 1e6,
                     "observer_numpy_ops": (t_obs - t_shared) / floor})
    s, sim, _ = chain_for(*LAWS[0], split=False)
    from svea_sim.joint import SimulatedJoint
    j = SimulatedJoint(sim.plant, sim.signal.rate_hz, s.scenario.q0)
    tau = np.array([0.5])
    t_plant = best_of(lambda: per_cycle(lambda _: (j.read(), j.write(tau)), range(a.cycles // 4)))
    t_pub = publishes_cost(a.cycles)
    res = {"benchmark": "cycle_cost", "command": "python bench/cycle_cost.py" + (f" --cycles {a.cycles}"),
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version(),
                       "numpy": np.__version__},
           "numpy_op_us": floor * 1e6, "chains": rows, "publishes_4_us": t_pub * 1e6,
           "plant_read_write_us": t_plant * 1e6, "substeps": j.substeps,
           "controllers_and_publishes_us": {r["controller"]: r["chain_us"] + t_pub * 1e6 for r in rows}}
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    print(f"numpy op floor {floor * 1e6:.2f} us; 4 publishes {t_pub * 1e6:.1f} us; plant read+write "
          f"{t_plant * 1e6:.1f} us ({j.substeps} RK4 sub-steps)")
    for r in rows:
        print(f"{r['controller']:22s} chain {r['chain_us']:5.1f} us  two chains {r['two_chains_us']:5.1f} us  "
              f"ratio {r['ratio_to_two_chains']:.2f}  = {r['numpy_ops_equivalent']:.0f} numpy ops; "
              f"with the publishes {r['chain_us'] + t_pub * 1e6:.1f} us; the observer adds "
              f"{r['observer_us']:.1f} us ({r['observer_numpy_ops']:.0f} numpy ops)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
