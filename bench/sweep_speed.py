#!/usr/bin/env python3
"""Speed benchmark for the Sec. V-A / Fig. 8 stability sweep.

Compares, in one run,

* **vectorised**: ``svea_sim.sweep.run_cells`` -- all cells of the Fig. 8 grid as
  one N-joint system, fixed-step RK4 (dt = 5e-4 s) on [plant; controller] states,
  controller evaluated at every stage (ideal continuous-rate mode);
* **naive baseline**: one ``scipy.integrate.solve_ivp`` call per cell on the SAME
  closed loop, built from the same core objects at N = 1
  (``build_cells([cell])``), with an ``rhs(t, z)`` that mirrors the inner ``rhs``
  of ``Simulation.run_ideal``.

Both verdicts come from ``svea_sim.metrics.growth_rate`` on |qdot| sampled every
1 ms on the same time grid (0, 1 ms, ..., duration - 1 ms), so for every timed cell
the stable/unstable verdicts and the growth rates are compared directly.

Baseline tolerances.  rtol = 1e-12, atol = 1e-15, not the textbook 1e-6 / 1e-9:
``growth_rate`` fits the |qdot| envelope down to 1e-12 of its peak, so a decaying
cell must be resolved over ~12 decades.  At 1e-6 / 1e-9 the decay hits the
solver's error floor (q sits at ~0.1 rad, so rtol*|q| ~ 1e-7 rad), the fit sees a
flat noise envelope, and 10 of the 60 verdicts flip (growth rates of -6 ... -9 1/s
come out as ~ +0.01); 1e-9 / 1e-12 and 1e-11 / 1e-14 still leave wrong or fragile
fits on the strongly damped cells.  At 1e-12 / 1e-15 the growth rates agree with
the vectorised run to ~3e-3 1/s (DOP853) or ~1.5e-2 1/s (RK45).  The verdict check
of every run tells whether other ``--rtol/--atol/--method`` are good enough.

Baseline method.  The default is DOP853, the fastest scipy method at these
tolerances (measured on all 60 cells: 189 s, against 975 s for RK45), so the
ratio is against the strongest naive baseline.  ``--baseline-cells K`` times an
evenly spread subset (two cells of every (K_e, sigma) stratum first) and
EXTRAPOLATES stratum by stratum, for slow methods such as RK45.

Goals (from the issue): full 60-cell grid in < 30 s, and >= 20x faster than the
naive per-cell baseline.

Run::

    cd /work/main && PYTHONPATH=src/svea_control:src/svea_sim python bench/sweep_speed.py

No ROS imports; numpy + scipy only.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import solve_ivp

from svea_sim.metrics import growth_rate
from svea_sim.plant import QDOT
from svea_sim.sweep import build_cells, grid_cells, run_cells

KE = [100.0, 10000.0]
KJ = [100.0, 200.0, 300.0, 400.0, 500.0]
SIGMA = [3.0, 4.0, 5.0, 6.0, 7.0, 8.0]

TIME_GOAL_S = 30.0
RATIO_GOAL = 20.0
LOG_DT = 1e-3


# --------------------------------------------------------------------------------------------
# machine / load
# --------------------------------------------------------------------------------------------
def _loadavg() -> list[float] | None:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except (OSError, AttributeError):
        return None


def _cpu_model() -> str | None:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def machine_info() -> dict:
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        "python_impl": platform.python_implementation(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }


# --------------------------------------------------------------------------------------------
# naive baseline: one solve_ivp per cell
# --------------------------------------------------------------------------------------------
def make_cell_rhs(sim, scen):
    """rhs(t, z) for one cell (N = 1): ``Simulation.ideal_rhs``, the very function
    ``run_ideal`` integrates, adapted to solve_ivp's flat state and argument order."""
    n, rows = sim.n, 4 + sim.torque.x.shape[0]
    closed_loop = sim.ideal_rhs(scen)

    def rhs(t: float, zf: np.ndarray) -> np.ndarray:
        dz, _ = closed_loop(zf.reshape(rows, n), t)
        return dz.ravel()

    return rhs


def run_cell_naive(cell, *, duration: float, method: str, rtol: float, atol: float, floor: float = 1e-12) -> dict:
    """Build, integrate and judge one cell; the whole thing is what gets timed."""
    sim, scen = build_cells([cell])
    scen = scen.with_duration(duration)
    ctrl = sim.torque
    ctrl.reset()
    z0 = np.concatenate([sim.plant.rest_state(scen.q0), ctrl.x]).ravel()
    k = int(round(duration / LOG_DT))
    t_eval = np.arange(k) * LOG_DT  # same grid as run_ideal's log (k % log_every == 0)
    sol = solve_ivp(make_cell_rhs(sim, scen), (0.0, duration), z0, method=method,
                    t_eval=t_eval, rtol=rtol, atol=atol)
    qdot = sol.y[QDOT][:, None] if sol.y.shape[1] else np.zeros((0, 1))
    t = sol.t
    g = float(growth_rate(t, qdot, floor=floor)[0]) if t.size >= 2 else math.nan
    return {"growth_rate": g, "stable": bool(g < 0.0), "nfev": int(sol.nfev),
            "status": int(sol.status), "message": str(sol.message), "n_samples": int(t.size)}


def _stratum(c) -> tuple[float, float]:
    """Cost stratum of a cell: (K_e, sigma).  Cost is set mostly by K_e (contact
    stiffness -> step size) and sigma (stable high-sigma cells are cheap for the
    adaptive solver); K_j matters little."""
    return (c[0], c[2])


def spread_subset(cells, k: int) -> list[int]:
    """k cells evenly spread over the grid: round r takes one cell from every
    (K_e, sigma) stratum, K_j rotating across strata and rounds, so any k that is a
    multiple of the stratum count (12) samples every stratum equally."""
    n = len(cells)
    if k >= n:
        return list(range(n))
    strata: dict[tuple[float, float], list[int]] = {}
    for i, c in enumerate(cells):
        strata.setdefault(_stratum(c), []).append(i)
    order: list[int] = []
    rounds = max(len(m) for m in strata.values())
    for r in range(rounds):
        # strata ordered sigma-major so that the first picks alternate K_e
        for s, key in enumerate(sorted(strata, key=lambda st: (st[1], st[0]))):
            members = strata[key]
            if r < len(members):
                order.append(members[(r + s) % len(members)])
    return sorted(order[:k])


def extrapolate(cells, times: dict[int, float]) -> tuple[float, str]:
    """Full-grid baseline time from the timed cells: the mean time of each stratum times
    its size, with (K_e, sigma) strata if all are sampled, else K_e strata, else the
    plain mean * N.  Exact when every cell is timed."""
    if len(times) == len(cells):
        return sum(times.values()), "none (all cells measured)"
    for name, key in (("stratified by (K_e, sigma)", _stratum), ("stratified by K_e", lambda c: c[0])):
        strata: dict = {}
        for i, c in enumerate(cells):
            strata.setdefault(key(c), []).append(i)
        if all(any(i in times for i in members) for members in strata.values()):
            total = 0.0
            for members in strata.values():
                ts = [times[i] for i in members if i in times]
                total += sum(ts) / len(ts) * len(members)
            return total, name
    return sum(times.values()) * len(cells) / len(times), "plain mean x N"


# --------------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of the vectorised full grid")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per cell")
    ap.add_argument("--dt", type=float, default=5e-4, help="RK4 step of the vectorised run")
    ap.add_argument("--baseline-cells", default="all", metavar="K",
                    help="time K evenly spread cells with solve_ivp and extrapolate the baseline "
                         "to the full grid (per (K_e, sigma) stratum); 'all' measures every cell")
    ap.add_argument("--method", default="DOP853", help="solve_ivp method of the baseline (DOP853: the "
                    "fastest scipy method at these tolerances, so the strongest baseline)")
    ap.add_argument("--rtol", type=float, default=1e-12,
                    help="solve_ivp rtol (1e-6 flips 10/60 verdicts, see module docstring)")
    ap.add_argument("--atol", type=float, default=1e-15, help="solve_ivp atol")
    ap.add_argument("--json", default="bench/results/sweep_speed.json", metavar="PATH",
                    help="where to write the JSON result")
    ap.add_argument("--quiet", action="store_true", help="no per-cell baseline lines")
    a = ap.parse_args(argv)
    if a.repeats < 1:
        ap.error("--repeats must be >= 1")

    cells = grid_cells(KE, KJ, SIGMA)
    n = len(cells)
    if str(a.baseline_cells).lower() == "all":
        n_base = n
    else:
        try:
            n_base = int(a.baseline_cells)
        except ValueError:
            ap.error(f"--baseline-cells: expected an integer or 'all', got {a.baseline_cells!r}")
        if n_base < 1:
            ap.error("--baseline-cells must be >= 1")
    info = machine_info()
    load_start = _loadavg()
    wall0 = time.perf_counter()
    print(f"sweep_speed: Fig. 8 grid, {n} cells (K_e {KE}, K_j {KJ}, sigma {SIGMA}), "
          f"{a.duration:g} s simulated each")
    print(f"machine: {info['platform']} | {info['cpu_model']} | cpus={info['cpu_count']} | "
          f"python {info['python']} numpy {info['numpy']} scipy {info['scipy']}")
    print(f"load average (1/5/15 min) at start: {load_start}")

    # -- 1. vectorised full grid ---------------------------------------------------------------
    vec_times: list[float] = []
    vec_loads: list[list[float] | None] = []
    rows = None
    for r in range(a.repeats):
        t0 = time.perf_counter()
        rows_r, _ = run_cells(cells, duration=a.duration, dt=a.dt)
        dt_r = time.perf_counter() - t0
        vec_times.append(dt_r)
        vec_loads.append(_loadavg())
        if rows is None:
            rows = rows_r
        else:  # deterministic: every repeat must give the same numbers
            same = all(x["growth_rate"] == y["growth_rate"] or (math.isnan(x["growth_rate"])
                       and math.isnan(y["growth_rate"])) for x, y in zip(rows, rows_r))
            if not same:
                print("WARNING: vectorised repeats differ")
        print(f"  vectorised run {r + 1}/{a.repeats}: {dt_r:.3f} s  (load {vec_loads[-1]})")
    vec_min = min(vec_times)
    vec_med = statistics.median(vec_times)

    # -- 2. naive per-cell baseline --------------------------------------------------------------
    idx = spread_subset(cells, n_base)
    extrapolated = len(idx) < n
    print(f"baseline: solve_ivp({a.method}, rtol={a.rtol:g}, atol={a.atol:g}) per cell, "
          f"{len(idx)}/{n} cells{' (subset, will extrapolate)' if extrapolated else ''}")
    base_rows: dict[int, dict] = {}
    base_times: dict[int, float] = {}
    for j, i in enumerate(idx):
        t0 = time.perf_counter()
        br = run_cell_naive(cells[i], duration=a.duration, method=a.method, rtol=a.rtol, atol=a.atol)
        base_times[i] = time.perf_counter() - t0
        base_rows[i] = br
        if not a.quiet:
            ke, kj, s = cells[i]
            elapsed = sum(base_times.values())
            eta = elapsed / (j + 1) * (len(idx) - j - 1)
            print(f"  [{j + 1:2d}/{len(idx)}] K_e={ke:g} K_j={kj:g} sigma={s:g}: {base_times[i]:6.2f} s, "
                  f"nfev={br['nfev']}, g={br['growth_rate']:+.4f}  (eta {eta:.0f} s)", flush=True)
    base_measured = sum(base_times.values())
    base_total, extrap_how = extrapolate(cells, base_times)
    load_end = _loadavg()

    # -- 3. verdict agreement --------------------------------------------------------------------
    assert rows is not None
    mismatches = []
    diffs = []
    for i in idx:
        gv, gb = rows[i]["growth_rate"], base_rows[i]["growth_rate"]
        if rows[i]["stable"] != base_rows[i]["stable"]:
            mismatches.append(i)
        d = abs(gv - gb) if math.isfinite(gv) and math.isfinite(gb) else (0.0 if gv == gb else math.inf)
        diffs.append(d)
    max_diff = max(diffs) if diffs else math.nan
    agree = not mismatches

    # -- 4. report -------------------------------------------------------------------------------
    print()
    print(f"{'K_e':>7} {'K_j':>5} {'sigma':>5} | {'g_vec':>9} {'g_ivp':>9} {'|diff|':>9} | "
          f"{'vec':>8} {'ivp':>8} | {'ivp s':>7} {'nfev':>7}")
    print("-" * 92)
    for k, i in enumerate(idx):
        ke, kj, s = cells[i]
        v, b = rows[i], base_rows[i]
        flag = "" if v["stable"] == b["stable"] else "  <-- MISMATCH"
        print(f"{ke:7g} {kj:5g} {s:5g} | {v['growth_rate']:+9.4f} {b['growth_rate']:+9.4f} {diffs[k]:9.2e} | "
              f"{'stable' if v['stable'] else 'UNSTAB':>8} {'stable' if b['stable'] else 'UNSTAB':>8} | "
              f"{base_times[i]:7.2f} {b['nfev']:7d}{flag}")
    print("-" * 92)
    n_stable = sum(r["stable"] for r in rows)
    print(f"vectorised verdicts: {n_stable}/{n} stable")
    print(f"verdict agreement on {len(idx)} timed cells: {'ALL AGREE' if agree else f'{len(mismatches)} MISMATCH(ES)'}; "
          f"max |growth_rate diff| = {max_diff:.3e} 1/s")
    print()
    print(f"vectorised full grid ({n} cells): min {vec_min:.3f} s, median {vec_med:.3f} s "
          f"over {a.repeats} runs {[round(x, 3) for x in vec_times]}")
    if extrapolated:
        print(f"naive baseline: {base_measured:.2f} s measured on {len(idx)} cells, "
              f"EXTRAPOLATED ({extrap_how}) to {n} cells: {base_total:.2f} s")
    else:
        print(f"naive baseline: {base_total:.2f} s measured on all {n} cells "
              f"(mean {base_total / n:.2f} s/cell)")
    ratio_med = base_total / vec_med
    ratio_min = base_total / vec_min
    time_ok = vec_med < TIME_GOAL_S
    ratio_ok = ratio_med >= RATIO_GOAL
    print(f"load average at end: {load_end}")
    print(f"goal full grid < {TIME_GOAL_S:g} s: {'MET' if time_ok else 'NOT MET'} (median {vec_med:.3f} s); "
          f"goal >= {RATIO_GOAL:g}x: {'MET' if ratio_ok else 'NOT MET'}")
    wall = time.perf_counter() - wall0
    print(f"benchmark wall time: {wall:.1f} s")

    result = {
        "benchmark": "sweep_speed",
        "grid": {"K_e": KE, "K_j": KJ, "sigma": SIGMA, "cells": n, "duration_s": a.duration},
        "machine": info,
        "load_average": {"start": load_start, "after_each_vectorised_run": vec_loads, "end": load_end},
        "vectorised": {"method": "fixed-step RK4, all cells as one N-joint system (run_cells)",
                       "dt": a.dt, "repeats": a.repeats, "times_s": vec_times,
                       "min_s": vec_min, "median_s": vec_med, "stable_cells": n_stable},
        "baseline": {"method": f"scipy.integrate.solve_ivp {a.method} per cell (N = 1)",
                     "rtol": a.rtol, "atol": a.atol, "cells_timed": len(idx), "cells_total": n,
                     "extrapolated": extrapolated,
                     "extrapolation": extrap_how,
                     "measured_s": base_measured, "total_s": base_total,
                     "per_cell": [{"cell": list(cells[i]), "time_s": base_times[i], "nfev": base_rows[i]["nfev"],
                                   "status": base_rows[i]["status"], "growth_rate": base_rows[i]["growth_rate"],
                                   "stable": base_rows[i]["stable"]} for i in idx]},
        "ratio_naive_over_vectorised": {"vs_median": ratio_med, "vs_min": ratio_min},
        "verdicts": {"cells_compared": len(idx), "all_agree": agree,
                     "mismatches": [list(cells[i]) for i in mismatches],
                     "max_abs_growth_rate_diff": max_diff,
                     "vectorised_growth_rate": {str(list(cells[i])): rows[i]["growth_rate"] for i in range(n)}},
        "goals": {"full_grid_under_s": TIME_GOAL_S, "full_grid_met": time_ok,
                  "ratio_at_least": RATIO_GOAL, "ratio_met": ratio_ok},
        "benchmark_wall_s": wall,
    }
    out = Path(a.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(f"wrote {out}")
    print(f"ratio naive/vectorised = {ratio_med:.1f}x (vs median; {ratio_min:.1f}x vs min)"
          f"{f' [baseline EXTRAPOLATED from {len(idx)}/{n} cells]' if extrapolated else f' [baseline measured on all {n} cells]'}")
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
