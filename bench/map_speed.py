#!/usr/bin/env python3
"""Speed of ``svea-sim map`` (the dense Fig. 8 map) against a plain per-cell solver.

Compares, in one run,

* **map**: :func:`svea_sim.stability_map.stability_map` on the full grid (default 80
  sigma x 50 K_j x 2 K_e = 8000 cells, 20 s each): the exact step response of each
  cell's linear closed loop on the 1 ms grid (matrix exponential), all cells at once,
  judged by ``growth_rate``, plus the sampled loop's spectral radius per cell;
* **baseline**: one ``scipy.integrate.solve_ivp`` per cell of the SAME closed loop
  (``Simulation.ideal_rhs`` of ``build_cells([cell])``, as ``bench/sweep_speed.py``),
  DOP853 at rtol = 1e-8, atol = 1e-11 (a tolerance a researcher would pick), sampled on
  the same 1 ms grid.  Verdict rule: ``growth_rate`` with ``floor`` = 1000 x rtol, so
  a response that decayed to the solver's error floor counts as decayed (fitted where
  it was still above that floor).  A stratified subset of cells (two per K_e x sigma
  decile) is timed and the full-grid time extrapolated stratum by stratum; the
  verdicts of the timed cells are compared with the map's.

The ratio (baseline / map, same run) is the figure of merit; goal >= 20x, and the map
under 60 s on this 2-core machine.

    python bench/map_speed.py [--per-stratum 2] [--json bench/results/map_speed.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from sweep_speed import machine_info, run_cell_naive  # noqa: E402

from svea_sim.stability_map import MapSpec, stability_map  # noqa: E402

RATIO_GOAL, TIME_GOAL_S = 20.0, 60.0
RTOL, ATOL = 1e-8, 1e-11


def strata(rows: list[dict], deciles: int = 10) -> dict[tuple, list[int]]:
    sig = np.array([r["sigma"] for r in rows])
    edges = np.quantile(sig, np.linspace(0, 1, deciles + 1)[1:-1])
    out: dict[tuple, list[int]] = {}
    for i, r in enumerate(rows):
        out.setdefault((r["K_e"], int(np.searchsorted(edges, r["sigma"], side="right"))), []).append(i)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--per-stratum", type=int, default=2, help="baseline cells timed per (K_e, sigma decile)")
    ap.add_argument("--json", default=str(HERE / "results" / "map_speed.json"))
    a = ap.parse_args()
    spec = MapSpec()
    t0 = time.perf_counter()
    rows = stability_map(spec)
    t_map = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    groups = strata(rows)
    times: dict[int, float] = {}
    agree, timed = 0, []
    for key, members in sorted(groups.items()):
        for i in rng.choice(members, size=min(a.per_stratum, len(members)), replace=False):
            r = rows[int(i)]
            t1 = time.perf_counter()
            res = run_cell_naive((r["K_e"], r["K_j"], r["sigma"]), duration=spec.duration, method="DOP853",
                                 rtol=RTOL, atol=ATOL, floor=1e3 * RTOL)
            times[int(i)] = time.perf_counter() - t1
            same = res["stable"] == r["stable_continuous"]
            agree += same
            timed.append({"K_e": r["K_e"], "K_j": r["K_j"], "sigma": r["sigma"], "seconds": times[int(i)],
                          "map_growth_rate": r["growth_rate"], "baseline_growth_rate": res["growth_rate"],
                          "same_verdict": bool(same)})
    t_base = sum(sum(times[i] for i in m if i in times) / sum(1 for i in m if i in times) * len(m)
                 for m in groups.values())
    ratio = t_base / t_map
    out = {"benchmark": "map_speed", "command": "python bench/map_speed.py" + "".join(f" {x}" for x in sys.argv[1:]),
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": machine_info(),
           "cells": len(rows), "duration_s": spec.duration, "map_s": t_map,
           "baseline": {"method": "DOP853", "rtol": RTOL, "atol": ATOL, "floor": 1e3 * RTOL,
                        "cells_timed": len(times), "seconds_timed": sum(times.values()),
                        "extrapolated_s": t_base, "verdicts_agree": f"{agree}/{len(times)}"},
           "ratio": ratio, "goals": {"ratio_ge_20": ratio >= RATIO_GOAL, "map_under_60_s": t_map < TIME_GOAL_S},
           "timed_cells": timed}
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    print(f"map: {len(rows)} cells in {t_map:.1f} s; baseline (DOP853 rtol {RTOL:g}): {len(times)} cells timed in "
          f"{sum(times.values()):.1f} s, full grid extrapolated {t_base:.0f} s; ratio {ratio:.0f}x; "
          f"verdicts agree on {agree}/{len(times)}")
    return 0 if all(out["goals"].values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
