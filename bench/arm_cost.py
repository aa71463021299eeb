#!/usr/bin/env python3
"""What one control cycle of a coupled arm costs in Python, part by part, in one process
with no DDS peer: the plant (read + write: RK4 sub-steps on (3)-(5) with the links' M(q),
C(q, qdot) qdot and tau_g(q) from Pinocchio's ``aba``) and the controller chain (signal
chain, (6) with tau_g(q) and its derivatives, the torque law, the passivity observer), for
the two-link ``planar2_svea`` and the 7-joint ``lwr7`` at 1 kHz and 3 kHz; against
references in the same run:

* ``plant_numpy_us`` -- the same plant integrated with RK4 on numpy arrays (the array
  right-hand side, FJRPlant.derivative): the baseline for the float kernel around ``aba``;
* ``aba_us`` -- one bare ``pinocchio.aba`` call on the arm: the floor of one RK4 stage;
* ``numpy_op_us`` -- one numpy add on 7-element arrays: the machine's per-operation floor.

``share_1khz`` is plant + chain as a share of the 1 ms period (the goal of the whole-arm
issue: a 7-joint composed cycle at 1 kHz under 50 % of a core, publishes and pacing on top).

    python bench/arm_cost.py [--cycles 2000] [--json bench/results/arm_cost.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from cycle_cost import NumpyJoint, best_of, per_cycle

HERE = Path(__file__).resolve().parent
ARMS = (("planar2_svea", "planar2_main"), ("lwr7", "lwr7_main"))
RATES = ((1000.0, "sim_svea_tc_df_1khz"), (3000.0, "sim_svea_tc_df"))


def arm_row(system: str, scenario: str, rate: float, controller: str, cycles: int) -> dict:
    import pinocchio as pin

    from svea_control.core.observer import ObserverParams
    from svea_control.runtime import ControllerChain, ImpedanceStage, TorqueStage
    from svea_control.core.observer import PassivityObserver
    from svea_sim.joint import SimulatedJoint
    from svea_sim.runner import load_setup

    st = load_setup(system, controller, scenario)
    sim = st.simulation()
    plant, sp, n = sim.plant, sim.signal, sim.n
    j = SimulatedJoint(plant, sp.rate_hz, st.scenario.q0, encoder_resolution=4.8e-6, tau_j_resolution=1e-3)
    tau = plant.tau_j(j.x)
    t_plant = best_of(lambda: per_cycle(lambda _: (j.read(), j.write(tau)), range(cycles)), reps=3)
    nj = NumpyJoint(plant, j.T, j.substeps, st.scenario.q0)
    t_np = best_of(lambda: per_cycle(lambda _: (nj.read(), nj.write(tau)), range(max(1, cycles // 4))), reps=3)
    obs = PassivityObserver(n, sp.dt, ObserverParams(), sim.gravity)
    chain = ControllerChain(ImpedanceStage(sim.impedance), sp, TorqueStage(sim.torque, sp.dt, observer=obs), sp,
                            st.scenario.q_d_ns, n)
    reads = [j.read() for _ in range(8)]
    t_chain = best_of(lambda: per_cycle(chain.update, [reads[k % 8] for k in range(cycles)]), reps=3)
    L = plant.links
    q, v, f = np.array(j.x[0]), np.zeros(n), np.ones(n)
    t_aba = best_of(lambda: per_cycle(lambda _: pin.aba(L.model, L.data, q, v, f), range(cycles * 4)), reps=3)
    total = (t_plant + t_chain) * 1e6
    return {"system": system, "joints": n, "rate_hz": rate, "controller": controller, "substeps": j.substeps,
            "plant_read_write_us": t_plant * 1e6, "plant_numpy_us": t_np * 1e6, "plant_ratio_to_numpy": t_plant / t_np,
            "aba_us": t_aba * 1e6, "plant_in_aba_calls": t_plant / t_aba, "chain_with_observer_us": t_chain * 1e6,
            "plant_and_chain_us": total, "share_of_period": total * 1e-6 * rate}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--json", default=str(HERE / "results" / "arm_cost.json"))
    a = ap.parse_args()
    u, w = np.ones(7), np.ones(7)
    floor = best_of(lambda: per_cycle(lambda _: u + w, range(a.cycles * 10)))
    rows = [arm_row(s, sc, r, c, a.cycles) for s, sc in ARMS for r, c in RATES]
    res = {"benchmark": "arm_cost", "command": f"python bench/arm_cost.py --cycles {a.cycles}",
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version(),
                       "numpy": np.__version__},
           "numpy_op_us": floor * 1e6, "rows": rows}
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    print(f"numpy op floor (7 elements) {floor * 1e6:.2f} us")
    for r in rows:
        print(f"{r['system']:13s} N={r['joints']} {r['rate_hz']:5.0f} Hz: plant {r['plant_read_write_us']:6.1f} us "
              f"({r['substeps']} sub-steps, {r['plant_in_aba_calls']:.0f} aba calls' worth; RK4 on numpy "
              f"{r['plant_numpy_us']:6.1f} us, ratio {r['plant_ratio_to_numpy']:.2f}), chain "
              f"{r['chain_with_observer_us']:5.1f} us; together {r['plant_and_chain_us']:6.1f} us = "
              f"{100 * r['share_of_period']:.0f} % of the period")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
