"""Everything :command:`svea-analyze` reports about a run, as one dict, plus the
Markdown report and the plots."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from svea_control.core.config import load_controller
from svea_control.core.params import ImpedanceGains

from ..metrics import REALTIME_VERDICT, collision_verdict
from ..plant import PlantParams
from .ideal import ideal_impedance_response
from .metrics import energy_check, ffill, q_d_steps, saturation_fraction, step_response, to_sim_result, tracking
from .run import RunData


def impedance_gains(run: RunData) -> ImpedanceGains:
    """K_p, K_d in force at the start (the impedance node's recorded parameters)."""
    ns = "/svea"
    p = run.parameters.get(f"{ns}/impedance_controller", {})
    if "stiffness" in p and "damping" in p:
        return ImpedanceGains.create(p["stiffness"], p["damping"], n=run.n)
    f = p.get("controller_file") or run.parameters.get(f"{ns}/torque_controller", {}).get("controller_file")
    if f:
        return load_controller(f, run.system.actuator).impedance
    raise ValueError("no impedance gains in the recording (impedance_controller parameters missing)")


def timing(run: RunData) -> dict[str, Any]:
    """Loop timing as the plant (or hardware) node accounted it, from its last
    /diagnostics status; plus what the recording itself shows (missing cycles)."""
    out: dict[str, Any] = {}
    for node in ("/svea/plant", "/svea/hardware"):
        d = run.diagnostics.get(node)
        if d:
            for k in ("latency_p50_us", "latency_p99_us", "latency_max_us", "late_fraction", "missing_fraction",
                      "watchdog_trips", "cycles", "overruns", "stale"):
                if k in d:
                    try:
                        out[k] = float(d[k])
                    except ValueError:
                        pass
            out["source"] = node
            break
    rows = run.t.size
    out["recorded_cycles"] = int(rows)
    out["cycles_without_state"] = int(np.sum(~np.isfinite(run.q[:, 0])))
    out["cycles_without_command"] = int(np.sum(~np.isfinite(run.tau_m_cmd[:, 0])))
    return out


def analyze(run: RunData, joint: int = 0) -> dict[str, Any]:
    """All metrics of one run (JSON-ready): the impedance, the steps and the collision of
    ``joint`` at the top level; for N joints each joint's under ``joints`` (by name), and
    the top-level collision is stable only when every joint's is."""
    plant = PlantParams.from_system(run.system)
    gains = impedance_gains(run)
    in_scen = run.t >= 0.0
    res: dict[str, Any] = {"file": str(run.path), "rate_hz": run.rate_hz, "cycles": int(run.t.size),
                           "duration_s": float(run.t[-1] - run.t[0]) if run.t.size else 0.0,
                           "scenario": run.scenario.name if run.scenario else None,
                           "law": run.parameters.get("/svea/torque_controller", {}).get("law"),
                           "K_p": gains.K_p.tolist(), "K_d": gains.K_d.tolist(),
                           "sigma": run.parameters.get("/svea/torque_controller", {}).get("sigma")}
    res["tracking"] = tracking(run, in_scen)
    res["saturation_fraction"] = saturation_fraction(run, in_scen)
    # ideal impedance from the first scenario row with a state
    ok = np.flatnonzero(in_scen & np.isfinite(run.q[:, 0]) & np.isfinite(run.q_d[:, 0]))
    q_id = i0 = None
    if ok.size > 1:
        i0 = int(ok[0])
        sl = slice(i0, None)
        q_id, _ = ideal_impedance_response(run.t[sl], run.q[i0], run.qdot[i0], ffill(run.q_d[sl]), run.tau_ext[sl],
                                           gains, plant, run.system.gravity)
        res["_ideal_q"] = q_id
    sim = to_sim_result(run)
    per = [_joint_metrics(run, sim, j, q_id, i0) for j in range(run.q.shape[1])]
    res.update(per[joint])
    if len(per) > 1:
        names = run.system.joint_names
        res["joints"] = {names[j]: per[j] for j in range(len(per))}
        if all("collision" in p for p in per):
            res["collision"] = dict(per[joint]["collision"],
                                    stable=all(p["collision"]["stable"] for p in per))
    e = energy_check(run, gains.K_p)
    res["energy"] = {"passive": e.passive, "generated_J": e.generated_J, "tolerance_J": e.tolerance_J,
                     "port_energy_J": e.port_energy_J, "segments": e.segments}
    res["_energy_curve"] = e.curve_J
    res["timing"] = timing(run)
    res["messages"] = run.counts
    return res


def _joint_metrics(run: RunData, sim: Any, joint: int, q_id: np.ndarray | None, i0: int | None) -> dict[str, Any]:
    """Joint ``joint``'s distance to the ideal impedance, its step responses and its
    collision verdict."""
    res: dict[str, Any] = {}
    if q_id is not None and i0 is not None:
        sl = slice(i0, None)
        err = run.q[sl] - q_id
        good = np.isfinite(err[:, joint])
        res["impedance"] = {"rms_rad": float(np.sqrt(np.mean(err[good, joint] ** 2))),
                            "max_rad": float(np.max(np.abs(err[good, joint])))}
        steps = q_d_steps(run, joint)
        ends = steps[1:] + [run.t.size]
        resp = []
        for a, b in zip(steps, ends):
            if a < i0:
                continue
            first = a == i0 or not np.isfinite(run.q_d[a - 1, joint])
            t0, t1 = float(run.t[a]), float(run.t[b - 1]) + run.dt
            # the first set-point moves the link from where it stands
            q_from = float(run.q[a, joint]) if first else float(run.q_d[a - 1, joint])
            q_to = float(run.q_d[a, joint])
            if q_from == q_to:
                continue
            m = step_response(run.t, run.q[:, joint], t0, t1, q_from, q_to)
            i = step_response(run.t[sl], q_id[:, joint], t0, t1, q_from, q_to)
            resp.append({"t_step": t0, "q_from": q_from, "q_to": q_to, "overshoot_percent": m.overshoot_percent,
                         "settling_time_s": m.settling_time_s, "ideal_overshoot_percent": i.overshoot_percent,
                         "ideal_settling_time_s": i.settling_time_s})
        res["steps"] = resp
    if run.scenario is not None and run.scenario.q_d_steps:
        t_col = run.scenario.last_step_time
        if float(run.t[-1]) - t_col >= 0.5:
            m = sim.window(0.0)
            v = collision_verdict(_cut(sim, m), t_col, joint, **({} if run.lockstep else REALTIME_VERDICT))
            res["collision"] = {"t": t_col, "stable": v.stable, "bounce_peaks_rad": v.bounce_peaks[:10],
                                "saturation_fraction": v.saturation_fraction,
                                "final_peak_to_peak_rad": v.final_peak_to_peak}
    return res


def _cut(sim, mask):
    import dataclasses
    return dataclasses.replace(sim, **{f: getattr(sim, f)[mask] for f in (
        "t", "q", "qdot", "qddot", "qddot_c", "theta", "tau_j", "tau_d", "tau_m", "q_d", "tau_ext", "saturated")})


def public(res: dict[str, Any]) -> dict[str, Any]:
    """The JSON part (drops the arrays kept for plotting)."""
    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items() if not str(k).startswith("_")}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            return clean(v.item())
        return v
    return clean(res)


def markdown(res: dict[str, Any]) -> str:
    """A short human-readable report."""
    r = public(res)
    f = lambda v, d=3: "-" if v is None else f"{v:.{d}g}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = [f"# Run {Path(r['file']).name}", "",
             f"{r['law']} at {r['rate_hz']:g} Hz, K_p={r['K_p']}, K_d={r['K_d']}, sigma={r['sigma']}, "
             f"{r['cycles']} cycles ({r['duration_s']:.2f} s), scenario {r['scenario']}", "",
             "| metric | value |", "|---|---|",
             f"| torque tracking RMS / max [Nm] | {f(r['tracking']['rms_Nm'])} / {f(r['tracking']['max_Nm'])} |",
             f"| saturation fraction | {f(r['saturation_fraction'])} |"]
    if "impedance" in r:
        lines.append(f"| q vs ideal impedance RMS / max [rad] | {f(r['impedance']['rms_rad'])} / "
                     f"{f(r['impedance']['max_rad'])} |")
    for s in r.get("steps", []):
        lines.append(f"| step {f(s['q_from'])} -> {f(s['q_to'])} at {s['t_step']:.2f} s: overshoot %, settling s "
                     f"(ideal) | {f(s['overshoot_percent'])}, {f(s['settling_time_s'])} "
                     f"({f(s['ideal_overshoot_percent'])}, {f(s['ideal_settling_time_s'])}) |")
    if "collision" in r:
        c = r["collision"]
        peaks = ", ".join(f"{1e3 * p:.1f}" for p in c["bounce_peaks_rad"][:6])
        lines.append(f"| after the collision at {c['t']:.2f} s | {'stable' if c['stable'] else 'NOT stable'}, "
                     f"bounces [mrad] {peaks}, saturated {f(c['saturation_fraction'])} |")
    for nm, jr in r.get("joints", {}).items():
        c = jr.get("collision")
        imp = jr.get("impedance")
        parts = []
        if imp is not None:
            parts.append(f"vs ideal impedance RMS {f(imp['rms_rad'])} rad")
        if c is not None:
            peaks = ", ".join(f"{1e3 * p:.1f}" for p in c["bounce_peaks_rad"][:4])
            parts.append(f"{'stable' if c['stable'] else 'NOT stable'} after the collision, bounces [mrad] {peaks}")
        lines.append(f"| {nm} | {'; '.join(parts) or '-'} |")
    e = r["energy"]
    lines.append(f"| actuator energy generated (max over constant-q_d stretches) [J] | {f(e['generated_J'])} (tolerance "
                 f"{f(e['tolerance_J'])}): {'passive' if e['passive'] else 'NOT passive'} |")
    tm = r["timing"]
    if "latency_p50_us" in tm:
        lines.append(f"| loop latency p50 / p99 / max [us] | {f(tm.get('latency_p50_us'), 4)} / "
                     f"{f(tm.get('latency_p99_us'), 4)} / {f(tm.get('latency_max_us'), 4)} |")
        lines.append(f"| late / missing cycles | {f(tm.get('late_fraction'))} / {f(tm.get('missing_fraction'))} |")
    lines.append(f"| cycles without state / command in the file | {tm['cycles_without_state']} / "
                 f"{tm['cycles_without_command']} |")
    return "\n".join(lines) + "\n"


def plots(run: RunData, res: dict[str, Any], out: Path, title: str | None = None) -> list[Path]:
    """Fig. 12/13-style scenario plot (one per joint) and the energy balance plot."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plots import plot_joints
    out.mkdir(parents=True, exist_ok=True)
    sim = to_sim_result(run)
    # one joint: scenario.png; N joints: scenario_<joint>.png each
    files = plot_joints(sim, out / "scenario.png", title or f"recorded run {run.path.name}", run.system.joint_names)
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    ax[0].plot(run.t, run.q[:, 0], label="q (recorded)")
    if "_ideal_q" in res:
        t_id = run.t[run.t.size - res["_ideal_q"].shape[0]:]
        ax[0].plot(t_id, res["_ideal_q"][:, 0], "--", label="q (ideal impedance)")
    ax[0].set_ylabel("[rad]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].plot(run.t, res["_energy_curve"], label="G: actuator work beyond the virtual spring, per constant-q_d stretch")
    ax[1].axhline(res["energy"]["tolerance_J"], color="k", lw=0.6, ls=":", label="tolerance on any rise of G")
    ax[1].set_ylabel("[J]")
    ax[1].set_xlabel("t [s]")
    ax[1].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    p = out / "impedance_energy.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    files.append(p)
    return files
