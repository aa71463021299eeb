"""``svea-sim``: the offline simulator's command line.

    svea-sim sweep --ideal --ke 100,10000 --kj 100,200,300,400,500 --sigma 3,4,5,6,7,8 \\
        --json sweep.json --plot fig8.png
    svea-sim fig9 --json fig9.json --plot fig9.png
    svea-sim collision --actuator svea --kd 20 --json svea.json --plot svea.png
    svea-sim run --system table2_svea --controller sim_svea_tc_df --scenario main --json out.json
    svea-sim demo --out runs/demo

Every verdict is read off the simulated response (growth rate, bounce heights,
saturation), never from the gain condition, which is reported beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from svea_control.argtypes import finite as _finite
from svea_control.argtypes import finite_list as _floats
from svea_control.argtypes import int_in
from svea_control.argtypes import EXIT_CODES, EXIT_CODES_STRICT, parse_args, parser, subparser
from svea_control.argtypes import positive as _positive
from svea_control.core import ActuatorParams, ConfigError, ImpedanceGains, sigma_min

from . import plots
from .progress import ProgressBar
from .runner import COLLISION_CONTROLLER, collision_summary, load_setup, run_setup, with_overrides
from .sweep import Example, grid_cells, run_cells


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    return obj


def write_json(data: Any, path: str | None) -> None:
    """Write to ``path`` ('-' for stdout); nothing when ``path`` is None."""
    if path is None:
        return
    text = json.dumps(_jsonable(data), indent=2)
    if path == "-":
        sys.stdout.write(text + "\n")
    else:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")


def _boundary(ke_values: Sequence[float], kj_values: Sequence[float], ex: Example) -> dict:
    """The (48) boundary sigma_min(K_j) for the plot, from the core's condition."""
    kj = np.linspace(min(kj_values) * 0.9, max(kj_values) * 1.1, 40)
    imp = ImpedanceGains.create(ex.K_p, ex.K_d)
    smin = np.array([sigma_min(ex.law, ActuatorParams.create(ex.B, k, ex.D_j), imp) for k in kj])
    return {ke: (smin, kj) for ke in ke_values}


def _bench_pairs(text: str) -> dict[str, Any]:
    """``KEY=VALUE,...`` -> a bench section (numbers; whole numbers as ints)."""
    out: dict[str, Any] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, eq, val = part.partition("=")
        if not eq or not key.strip():
            raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {part!r}")
        try:
            v = float(val)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key.strip()}: expected a number, got {val!r}") from None
        out[key.strip()] = int(v) if v.is_integer() and "." not in val and "e" not in val.lower() else v
    return out


def cmd_sweep(a: argparse.Namespace) -> dict:
    ex = Example()
    cells = grid_cells(a.ke, a.kj, a.sigma)
    t0 = time.perf_counter()
    rows, _ = run_cells(cells, duration=a.duration, dt=a.dt, ex=ex, ideal=a.ideal,
                        method="rk4" if a.rk4 else "exact", progress=ProgressBar(f"sweep {len(cells)} cells"),
                        bench=a.bench)
    if a.bench:
        for r in rows:
            r["bench"] = dict(a.bench)
    wall = time.perf_counter() - t0
    write_json(rows, a.json)
    if a.plot:
        plots.plot_sweep(rows, _boundary(a.ke, a.kj, ex), a.plot)
    n_st = sum(r["stable"] for r in rows)
    n_cond = sum(r["condition"] for r in rows)
    viol = sum(r["condition"] and not r["stable"] for r in rows)
    _say(a, f"{len(rows)} cells in {wall:.1f} s: {n_st} stable, {n_cond} meet (48), "
            f"{viol} meet (48) but are unstable")
    return {"rows": rows, "wall_time_s": wall}


def cmd_fig9(a: argparse.Namespace) -> dict:
    cells = [(a.ke, a.kj, s) for s in a.sigma]
    rows, res = run_cells(cells, duration=a.duration, dt=a.dt, ideal=True, method="rk4",
                          progress=ProgressBar("fig9"))
    out = [{"sigma": r["sigma"], "stable": r["stable"], "growth_rate": r["growth_rate"],
            "condition": r["condition"]} for r in rows]
    write_json(out, a.json)
    if a.plot:
        traces = [(f"sigma = {r['sigma']:g}: {'stable' if r['stable'] else 'unstable'}, "
                   f"growth rate {r['growth_rate']:+.3f} 1/s", res.t, res.q[:, i])
                  for i, r in enumerate(rows)]
        plots.plot_responses(traces, a.plot, f"K_j = {a.kj:g}, K_e = {a.ke:g} (Fig. 9)", "q [rad]")
    for r in out:
        _say(a, f"sigma = {r['sigma']:g}: {'stable' if r['stable'] else 'UNSTABLE'} "
                f"(growth rate {r['growth_rate']:+.3f} 1/s, condition (48) {'met' if r['condition'] else 'violated'})")
    return {"rows": out}


def _collision(a: argparse.Namespace, actuator: str, kd: float | None, sigma: float | None,
               controller: str | None = None) -> tuple[dict, Any, Any]:
    setup = load_setup(a.system or f"table2_{actuator}", controller or a.controller or COLLISION_CONTROLLER[actuator],
                       a.scenario)
    setup = with_overrides(setup, K_d=kd, sigma=sigma, duration=a.duration)
    if (actuator == "svea") == setup.system.actuator.is_sea:
        raise ConfigError("--actuator", f"{actuator} does not match the system file {setup.names['system']}")
    t0 = time.perf_counter()
    r = run_setup(setup, progress=ProgressBar(f"{setup.controller.torque.law} K_d={setup.controller.impedance.K_d[0]:g}"))
    summary = collision_summary(setup, r, time.perf_counter() - t0)
    return summary, r, setup


def _title(s: dict) -> str:
    verdict = "stable" if s["stable_after_collision"] else "NOT stable"
    worst = f" (worst: {s['judged_joint']})" if "judged_joint" in s else ""
    return (f"{s['law']}  sigma = {s['sigma']}  K_p = {s['K_p']:g}  K_d = {s['K_d']:g}:  {verdict} after the "
            f"collision{worst}, saturated {100 * s['saturation_fraction_after_collision']:.1f} % of the cycles "
            f"after it")


def cmd_collision(a: argparse.Namespace) -> dict:
    s, r, _ = _collision(a, a.actuator, a.kd, a.sigma_override)
    write_json(s, a.json)
    if a.plot:
        plots.plot_scenario(r, a.plot, _title(s))
    _say(a, _title(s))
    return s


def cmd_run(a: argparse.Namespace) -> dict:
    setup = load_setup(a.system, a.controller, a.scenario)
    setup = with_overrides(setup, duration=a.duration)
    t0 = time.perf_counter()
    r = run_setup(setup, ideal=a.ideal, progress=ProgressBar(setup.controller.torque.law))
    s = collision_summary(setup, r, time.perf_counter() - t0)
    write_json(s, a.json)
    if a.plot:
        plots.plot_joints(r, a.plot, _title(s), setup.system.joint_names)
    _say(a, _title(s))
    return s


DEMO_RUNS = (
    ("svea_kd20", "svea", 20.0, "Fig. 13: SvEA TC-DF, K_d = 20"),
    ("sea_kd20", "sea", 20.0, "Fig. 12a: SEA TC-DF, K_d = 20"),
    ("sea_kd5", "sea", 5.0, "Fig. 12b: SEA TC-DF, K_d = 5"),
)


def cmd_demo(a: argparse.Namespace) -> dict:
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict] = {}
    for name, act, kd, caption in DEMO_RUNS:
        s, r, _ = _collision(a, act, kd, None)
        plots.plot_scenario(r, out / f"{name}.png", f"{caption}\n{_title(s)}")
        s["plot"] = str(out / f"{name}.png")
        results[name] = s
    write_json(results, str(out / "summary.json"))
    lines = ["# svea demo: the main scenario of Sec. V-B (offline simulator)", "",
             "| run | law | K_d | stable after collision | saturated after collision | bounce heights [mrad] |",
             "|---|---|---|---|---|---|"]
    for name, s in results.items():
        peaks = ", ".join(f"{1e3 * p:.1f}" for p in s["bounce_peaks"][:5])
        lines.append(f"| {name} | {s['law']} | {s['K_d']:g} | {'yes' if s['stable_after_collision'] else 'NO'} | "
                     f"{100 * s['saturation_fraction_after_collision']:.1f} % | {peaks} |")
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"\nplots and summary.json in {out}/")
    return results


def cmd_map(a: argparse.Namespace) -> dict:
    from .stability_map import MapSpec, sigma_48, stability_map, summary

    spec = MapSpec(K_e=tuple(a.ke), sigma=tuple(np.linspace(a.sigma_min, a.sigma_max, a.sigma_cells)),
                   K_j=tuple(np.linspace(a.kj_min, a.kj_max, a.kj_cells)), rate_hz=a.rate, delay=a.delay,
                   duration=a.duration)
    t0 = time.perf_counter()
    rows = stability_map(spec, progress=ProgressBar(f"map {len(spec.K_e) * len(spec.K_j) * len(spec.sigma)} cells"))
    wall = time.perf_counter() - t0
    res = {"rate_hz": a.rate, "delay_cycles": a.delay, "duration_s": a.duration, "wall_time_s": wall,
           "summary": summary(rows), "cells": rows}
    write_json(res, a.json)
    if a.plot:
        plots.plot_map(rows, sigma_48, a.rate, a.delay, a.plot)
    for ke, s in res["summary"].items():
        _say(a, f"K_e = {ke}: {s['cells']} cells, {s['meet_48']} meet (48); of those unstable: "
                f"{s['meet_48_unstable_continuous']} continuous, {s['meet_48_unstable_sampled']} at {a.rate:g} Hz "
                f"{a.delay} cycle(s) late")
    _say(a, f"{len(rows)} cells in {wall:.1f} s")
    return res


TABLE3_RUNS = (
    ("sea_high", "table2_sea", "table3_sea_high", "Fig. 14a: SEA TC-DF, Table III high gain set"),
    ("sea_low", "table2_sea", "table3_sea_low", "Fig. 14b: SEA TC-DF, Table III low gain set"),
    ("svea", "table2_svea", "table3_svea", "Fig. 15: SvEA TC-DF, Table III gain set"),
)


def cmd_table3(a: argparse.Namespace) -> dict:
    """The Table III gain sets of the experiments (Sec. V-C) on the main scenario: the
    response, the passivity observer's energy, and the continuous and sampled verdicts."""
    from svea_control.core.guard import SampledGuard, check_gains
    from svea_control.core.observer import ObserverParams
    from svea_control.core.sampled import Link

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict] = {}
    for name, system, controller, caption in TABLE3_RUNS:
        setup = with_overrides(load_setup(system, controller, a.scenario), duration=a.duration)
        sim = setup.simulation(observer=ObserverParams())
        t0 = time.perf_counter()
        r = sim.run(setup.scenario, progress=ProgressBar(name))
        s = collision_summary(setup, r, time.perf_counter() - t0)
        c, pl = setup.controller, setup.system.plant
        link = Link(M=float(pl.get("M", 1.0)), D_l=float(pl.get("D_l", 0.0)), D_m=float(pl.get("motor_viscous", 0.0)))
        v = check_gains(setup.system.actuator, c.impedance, c.torque,
                        sampled=SampledGuard(c.signal.rate_hz, c.signal.delay_samples, link, chain=c.signal))
        s.update(energy_generated_J=sim.observer.energy_generated_J, passivity_events=sim.observer.events,
                 guard_accepts=v.accepted, sampled_decay_rate=v.sampled_decay_rate, guard=v.reason)
        plots.plot_scenario(r, out / f"{name}.png", f"{caption}\n{_title(s)}")
        s["plot"] = str(out / f"{name}.png")
        results[name] = s
    write_json(results, str(out / "summary.json"))
    lines = ["# Table III gain sets on the main scenario (offline simulator)", "",
             "| run | law | sigma | K_d | (25)-(27)/(39) | sampled guard (3 kHz) | stable after collision | "
             "energy generated [J] | bounce heights [mrad] |", "|---|---|---|---|---|---|---|---|---|"]
    for name, s in results.items():
        peaks = ", ".join(f"{1e3 * p:.1f}" for p in s["bounce_peaks"][:5])
        lines.append(f"| {name} | {s['law']} | {s['sigma']:g} | {s['K_d']:g} | "
                     f"{'holds' if s['passivity']['sufficient_condition'] else 'violated'} | "
                     f"{'accepts' if s['guard_accepts'] else 'refuses'} | "
                     f"{'yes' if s['stable_after_collision'] else 'NO'} | {s['energy_generated_J']:.4f} | {peaks} |")
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"\nplots and summary.json in {out}/")
    return results


def cmd_bench_study(a: argparse.Namespace) -> dict:
    """Sec. V-C on the bench model (:mod:`svea_sim.bench_study`): every setting of the
    study file on the four experimental cases; the table, the smallest setting that
    reproduces the bench's ordering, and Fig. 14/15-style plots of it and of the ideal plant."""
    from . import bench_study as bs

    study = bs.load_study(a.study)
    if a.duration is not None:
        study = dataclasses.replace(study, duration=a.duration)
    if a.seeds is not None:
        study = dataclasses.replace(study, seeds=tuple(a.seeds))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    bar = ProgressBar("bench-study")
    settings = bs.run_study(study, jobs=a.jobs, progress=lambda i, n: bar(i / n))
    bar(1.0)
    found = bs.smallest_reproducing(study, settings)
    lines = ["# The bench study (svea-sim bench-study)", "",
             f"Study `{a.study}`; verdicts from the simulator's collision criteria for runs that are not "
             "deterministic (saturation at most 10 % of the final 2 s); S stable, U unstable, the final "
             "saturation fraction in brackets.", ""] + bs.table(study, settings) + [""]
    if found:
        lines.append("Smallest settings that reproduce the bench's ordering: " +
                     "; ".join(f"**{s.label}**" for s in found) + ".")
    else:
        lines.append("No setting of this study reproduces the bench's ordering.")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    plotted = []
    for tag, st in (("ideal", settings[0]),) + ((("reproduces", found[0]),) if found else ()):
        runs = []
        for c in study.cases:
            _, r = bs.run_case(c, study.scenario, study.duration, {**st.bench, "seed": study.seeds[0]})
            verdict = "stable" if st.runs[c.name][0]["stable"] else "unstable"
            runs.append((f"{c.caption}: {verdict} here", r))
        plotted.append(str(plots.plot_bench_cases(runs, out / f"{tag}.png", f"Main scenario, {st.label}")))
    res = {"study": a.study, "cases": [dataclasses.asdict(c) for c in study.cases],
           "settings": [{"label": s.label, "effect": s.effect, "value": s.value, "bench": s.bench,
                         "reproduces": s.reproduces(study.cases), "runs": s.runs} for s in settings],
           "reproducing": [s.label for s in found], "plots": plotted, "wall_time_s": time.perf_counter() - t0}
    write_json(res, str(out / "summary.json"))
    print("\n".join(lines[4:]))
    print(f"{len(settings)} settings in {res['wall_time_s']:.0f} s; table, plots and summary in {out}/")
    return res


def _say(a: argparse.Namespace, text: str) -> None:
    if getattr(a, "json", None) != "-":
        print(text)


STRICT_HELP = "exit 1 when a judged run is unstable"


def build_parser() -> argparse.ArgumentParser:
    p = parser("svea-sim", __doc__.split("\n\n")[0] + "\n\n" + __doc__.split("\n\n")[2],
               examples=("svea-sim demo --out runs/demo",
                         "svea-sim sweep --ideal --plot runs/fig8.png",
                         "svea-sim collision --actuator sea --kd 5 --json -",
                         "svea-sim map --rate 1000 --delay 1 --plot runs/map.png",
                         "svea-sim SUBCOMMAND --help"),
               exit_codes=EXIT_CODES_STRICT)
    sub = p.add_subparsers(dest="command", required=True, metavar="SUBCOMMAND")

    sw = subparser(sub, "sweep", "Fig. 8: stability over (K_e, K_j, sigma)",
                   examples=("svea-sim sweep --ideal --ke 100,10000 --kj 100,200,300,400,500 --sigma 3,4,5,6,7,8 "
                             "--json runs/sweep.json --plot runs/fig8.png",),
                   exit_codes=EXIT_CODES_STRICT)
    sw.add_argument("--ideal", action="store_true", help="Sec. V-A ideal mode (exact signals, continuous rate)")
    sw.add_argument("--ke", type=_floats, default=[100.0, 10000.0], metavar="LIST",
                    help="environment stiffnesses K_e [Nm/rad], comma-separated (0: none)")
    sw.add_argument("--kj", type=_floats, default=[100.0, 200.0, 300.0, 400.0, 500.0], metavar="LIST",
                    help="joint stiffnesses K_j [Nm/rad], comma-separated")
    sw.add_argument("--sigma", type=_floats, default=[3.0, 4.0, 5.0, 6.0, 7.0, 8.0], metavar="LIST",
                    help="tuning parameters sigma of (47), comma-separated")
    sw.add_argument("--duration", type=_positive, default=20.0, help="simulated seconds per cell")
    sw.add_argument("--rk4", action="store_true",
                    help="ideal mode: integrate with RK4 at --dt instead of the exact step response of the linear loop")
    sw.add_argument("--dt", type=_positive, default=5e-4, help="ideal mode with --rk4: the RK4 step [s]")
    sw.add_argument("--bench", type=_bench_pairs, default=None, metavar="KEY=VALUE,...",
                    help="discrete mode: bench-model effects in every cell, e.g. measurement_delay=2,sensor_fn=200 "
                         "(the keys of a system file's bench section, without noise)")

    f9 = subparser(sub, "fig9", "Fig. 9: the responses around the (48) border for one K_j",
                   examples=("svea-sim fig9 --json runs/fig9.json --plot runs/fig9.png",
                             "svea-sim fig9 --kj 300 --sigma 4,5,6"),
                   exit_codes=EXIT_CODES_STRICT)
    f9.add_argument("--kj", type=_positive, default=200.0, help="joint stiffness K_j [Nm/rad]")
    f9.add_argument("--ke", type=_finite, default=10000.0, help="environment stiffness K_e [Nm/rad] (0: none)")
    f9.add_argument("--sigma", type=_floats, default=[5.0, 6.0, 7.0], metavar="LIST",
                    help="tuning parameters sigma of (47), comma-separated")
    f9.add_argument("--duration", type=_positive, default=20.0, help="simulated seconds")
    f9.add_argument("--dt", type=_positive, default=5e-4, help="RK4 step [s]")

    co = subparser(sub, "collision", "Sec. V-B main scenario for one actuator (Fig. 12/13)",
                   examples=("svea-sim collision --actuator svea --kd 20 --json runs/svea.json --plot runs/svea.png",
                             "svea-sim collision --actuator sea --kd 5 --strict"),
                   exit_codes=EXIT_CODES_STRICT)
    co.add_argument("--actuator", choices=("sea", "svea"), required=True,
                    help="sea: Table II SEA with the SEA TC-DF; svea: Table II SvEA with the SvEA TC-DF")
    co.add_argument("--kd", type=_positive, default=None, help="impedance damping K_d [Nm s/rad] (default: the "
                    "controller file's)")
    co.add_argument("--sigma", dest="sigma_override", type=_positive, default=None, metavar="SIGMA",
                    help="tuning parameter sigma (default: the controller file's)")

    ru = subparser(sub, "run", "any system, controller and scenario YAML combination",
                   examples=("svea-sim run --system table2_svea --controller svea_tc_vs --scenario main --json -",
                             "svea-sim run --ideal --controller sim_svea_tc_df --duration 8"),
                   exit_codes=EXIT_CODES_STRICT)
    ru.add_argument("--ideal", action="store_true", help="Sec. V-A ideal mode (exact signals, continuous rate)")

    de = subparser(sub, "demo", "the main scenario for SvEA K_d = 20, SEA K_d = 20 and K_d = 5: plots and a summary",
                   examples=("svea-sim demo --out runs/demo",), exit_codes=EXIT_CODES)
    de.add_argument("--out", default="runs/demo", help="directory for the plots and summary")

    mp = subparser(sub, "map", "dense Fig. 8 map: the ideal continuous loop and the sampled loop, per K_e",
                   examples=("svea-sim map --json runs/map.json --plot runs/map.png",
                             "svea-sim map --rate 500 --delay 1 --ke 10000 --sigma-cells 40 --kj-cells 25"),
                   exit_codes=EXIT_CODES)
    mp.add_argument("--rate", type=_positive, default=3000.0, help="control rate of the sampled loop [Hz]")
    mp.add_argument("--delay", type=int_in(0, 1000), default=0, metavar="CYCLES",
                    help="whole periods between a state and its command's application")
    mp.add_argument("--ke", type=_floats, default=[100.0, 10000.0], metavar="LIST",
                    help="environment stiffnesses K_e [Nm/rad], comma-separated")
    mp.add_argument("--sigma-min", type=_positive, default=2.0, help="smallest sigma of the grid")
    mp.add_argument("--sigma-max", type=_positive, default=10.0, help="largest sigma of the grid")
    mp.add_argument("--sigma-cells", type=int_in(2, 2000), default=80, help="sigma values of the grid")
    mp.add_argument("--kj-min", type=_positive, default=50.0, help="smallest K_j of the grid [Nm/rad]")
    mp.add_argument("--kj-max", type=_positive, default=600.0, help="largest K_j of the grid [Nm/rad]")
    mp.add_argument("--kj-cells", type=int_in(2, 2000), default=50, help="K_j values of the grid")
    mp.add_argument("--duration", type=_positive, default=20.0, help="simulated seconds per cell")
    mp.add_argument("--json", metavar="PATH", default=None, help="write every cell as JSON ('-': stdout)")
    mp.add_argument("--plot", metavar="PNG", default=None, help="write the figure")

    t3 = subparser(sub, "table3", "Sec. V-C: the Table III gain sets on the main scenario, plots and a summary",
                   examples=("svea-sim table3 --out runs/table3",), exit_codes=EXIT_CODES)
    t3.add_argument("--out", default="runs/table3", help="directory for the plots and summary")
    t3.add_argument("--scenario", default="main", help="scenario YAML (path or name under config/scenarios)")
    t3.add_argument("--duration", type=_positive, default=None, help="override the scenario duration [s]")

    bs = subparser(sub, "bench-study", "Sec. V-C on the bench model: which effect makes the cases fail as the "
                   "bench did (Fig. 14/15)",
                   examples=("svea-sim bench-study --out runs/bench_study",
                             "svea-sim bench-study --study my_study.yaml --seeds 1,2,3 --jobs 2"),
                   exit_codes=EXIT_CODES)
    bs.add_argument("--study", default="bench", help="study YAML (path or name under config/studies)")
    bs.add_argument("--out", default="runs/bench_study", help="directory for the table, plots and summary")
    bs.add_argument("--duration", type=_positive, default=None, help="override the scenario duration [s]")
    bs.add_argument("--seeds", type=lambda v: [int_in(0, 2**53)(x) for x in v.split(",")], default=None,
                    metavar="LIST", help="noise seeds, comma-separated (default: the study file's)")
    bs.add_argument("--jobs", type=int_in(0, 256), default=0, help="processes (0: one per CPU)")

    for sp in (co, ru, de):
        sp.add_argument("--system", default=None if sp is not ru else "table2_svea",
                        help="system YAML (path or name under config/systems)" if sp is ru else
                        "system YAML (path or name under config/systems; default: the actuator's Table II)")
        sp.add_argument("--controller", default=None if sp is not ru else "sim_svea_tc_df",
                        help="controller YAML (path or name under config/controllers)" if sp is ru else
                        "controller YAML (path or name under config/controllers; default: the actuator's)")
        sp.add_argument("--scenario", default="main", help="scenario YAML (path or name under config/scenarios)")
        sp.add_argument("--duration", type=_positive, default=None, help="override the scenario duration [s]")
    for sp in (sw, f9, co, ru):
        sp.add_argument("--json", metavar="PATH", default=None, help="write the JSON summary ('-': stdout)")
        sp.add_argument("--plot", metavar="PNG", default=None, help="write the figure")
        sp.add_argument("--strict", action="store_true", help=STRICT_HELP)
    return p


COMMANDS = {"sweep": cmd_sweep, "fig9": cmd_fig9, "collision": cmd_collision, "run": cmd_run, "demo": cmd_demo,
            "table3": cmd_table3, "map": cmd_map, "bench-study": cmd_bench_study}


def unstable(command: str, res: dict) -> bool:
    """Whether a judged run of ``command`` came out unstable (what ``--strict`` exits 1 on)."""
    if command in ("sweep", "fig9"):
        return not all(r["stable"] for r in res["rows"])
    if command in ("collision", "run"):
        return res.get("stable_after_collision") is False
    return False


def main(argv: Sequence[str] | None = None) -> int:
    p = build_parser()
    a = parse_args(p, argv)
    try:
        res = COMMANDS[a.command](a)
    except ConfigError as exc:
        p.exit(2, f"svea-sim: error: {exc}\n")
    except OSError as exc:   # an output path that cannot be written
        p.exit(2, f"svea-sim: error: cannot write {exc.filename or ''}: {exc.strerror or exc}\n")
    if getattr(a, "strict", False) and unstable(a.command, res):
        print(f"svea-sim: {a.command}: unstable (--strict)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
