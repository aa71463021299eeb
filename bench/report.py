#!/usr/bin/env python3
"""Write bench/README.md from the results in bench/results/*.json (the tables are never
edited by hand: rerun a benchmark, then this).

    python bench/report.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def load(name: str) -> dict | None:
    p = HERE / "results" / name
    return json.loads(p.read_text()) if p.exists() else None


def header(d: dict) -> str:
    m = d.get("machine", {})
    return (f"Command: `{d.get('command', '?')}`; {d.get('date', 'date not recorded')}; "
            f"{m.get('platform', '?')}, {m.get('cpus', m.get('cpu_count', '?'))} CPUs, Python {m.get('python', '?')}.")


def fmt_cpu(v: float | None) -> str:
    return "-" if v is None else f"{v:.0f} %"


def _row(rows: list[dict], **match) -> dict | None:
    return next((r for r in rows if all(r.get(k) == v for k, v in match.items())), None)


def _hardware_why(runs: list[dict]) -> list[str]:
    """Why the CAN rows miss at 3 kHz: the bus arithmetic of the profile, and the virtual
    joint's own CPU time per cycle against the receive window."""
    from svea_control.core.config import config_dir
    from svea_control.hal.bus_load import bus_load
    from svea_control.hal.profile import load_profile

    b = bus_load(load_profile(config_dir() / "can" / "dlr_bench.yaml"))
    out = [f"  The CAN rows: on a real 1 Mbit/s bus dlr_bench cannot run at 3 kHz whatever the host's speed: "
           f"one cycle is {b.cycle_bits} bits with worst-case stuffing, {100 * b.utilization(3000.0):.0f} % of "
           f"the bus, and the state needs {1e6 * b.state_time_s():.0f} us on the wire against a 200 us receive "
           f"window; at most {b.max_rate_hz(0.6):.0f} Hz (`python -m svea_control.hal.bus_load dlr_bench "
           "--rate 3000`). The buses here have no bit timing; there the cycles miss because the virtual "
           "joint, written in Python, takes longer than the window to answer a sync"]
    r = _row(runs, deployment="composed_hardware_process", rate_hz=3000.0)
    if r is not None and r["cpu_percent"].get("virtual_joint"):
        us = r["cpu_percent"]["virtual_joint"] * 1e-2 / 3000.0 * 1e6
        out[-1] += (f": in its own process it used {r['cpu_percent']['virtual_joint']:.0f} % of a core, "
                    f"{us:.0f} us of CPU per 333 us cycle (its plant, the frames, the UDP sockets)")
    out[-1] += "."
    return out


def goals(ll: dict) -> list[str]:
    """The goals of the one-process work, checked against this run's rows."""
    fl, runs = ll["floor"], ll["runs"]
    out = ["Goals, checked against this run:", ""]
    cc = load("cycle_cost.json")
    plant_share = cc["plant_read_write_us"] * 1e-6 * 3000.0 * 100.0 if cc else None
    plant_word = "float kernel" if cc and "plant_numpy_us" in cc else "RK4"
    for dep, floor in (("composed", "pacing"), ("composed_fifo", "pacing_fifo"), ("composed_hardware", "pacing"),
                       ("composed_hardware_in_thread", "pacing"), ("composed_hardware_process", "pacing")):
        r, f = _row(runs, deployment=dep, rate_hz=3000.0), _row(fl, name=floor, rate_hz=3000.0)
        if r is None or f is None or r.get("late_fraction") is None:
            continue
        ratio = r["late_fraction"] / f["late_fraction"] if f["late_fraction"] else float("inf")
        cpu = max((v for v in r["cpu_percent"].values() if v is not None), default=float("nan"))
        plant_note = (f"; the simulated plant's {plant_word} alone is ~{plant_share:.0f} % of a core at 3 kHz "
                      "(bench/cycle_cost.py)") if plant_share else ""
        ok = ratio <= 1.5 and not r.get("stalls_over_5ms") and (r.get("missing_fraction") or 0) < 0.01 and cpu < 50
        out.append(f"* {dep} at 3 kHz: late {100 * r['late_fraction']:.2f} % = {ratio:.1f} x the {floor} floor "
                   f"(goal <= 1.5 x), missing {100 * (r.get('missing_fraction') or 0):.1f} %, "
                   f"{r.get('stalls_over_5ms')} stalls over 5 ms (goal 0), busiest process {cpu:.0f} % of a core "
                   f"(goal < 50 %){plant_note if dep.startswith('composed') and 'hardware' not in dep else ''}: "
                   f"{'met' if ok else 'not met'}.")
    out += _hardware_why(runs)
    r = _row(runs, deployment="split", rate_hz=3000.0)
    if r is not None and r.get("tau_d_age_p99_cycles") is not None:
        out.append(f"* split at 3 kHz: tau_d age p99 {r['tau_d_age_p99_cycles']:.0f} cycles (goal <= 3), torque "
                   f"loop late {100 * r['late_fraction']:.2f} %: "
                   f"{'met' if r['tau_d_age_p99_cycles'] <= 3 else 'not met'}.")
    r, f = _row(runs, deployment="separate", rate_hz=1000.0), _row(fl, name="pingpong", rate_hz=1000.0)
    if r is not None and f is not None and f["late_fraction"]:
        ratio = r["late_fraction"] / f["late_fraction"]
        out.append(f"* separate at 1 kHz (stretch): late {100 * r['late_fraction']:.1f} % = {ratio:.0f} x the "
                   f"ping-pong floor (goal <= 3 x): {'met' if ratio <= 3 else 'not met'}.")
    return out


def main() -> int:
    out = ["# Benchmarks", "",
           "Run on demand (`make bench`), never in the test suite. Each compares against a baseline or",
           "the machine's floor measured in the same run: the shared 2-core machines here drift 2x",
           "within an hour, so only same-run ratios carry over. Generated by `bench/report.py` from",
           "`bench/results/*.json`.", ""]
    ll = load("loop_latency.json")
    if ll:
        from loop_latency import table
        out += ["## How fast the loop closes (`bench/loop_latency.py`)", "", header(ll), "",
                "Late: the joint's cycle woke (composed, split) or the command came (separate) more than one",
                "period late;",
                "missing: no command for the cycle; jitter: wake-up error of the cycle thread; latency: state in",
                "to command ready (composed), or state published to command received (separate).", "",
                "Hardware rows: a cycle without a complete state from the joint counts as missing.", "",
                table(ll["runs"], ll["floor"]), "", *goals(ll), ""]
    cc = load("cycle_cost.json")
    if cc:
        out += ["## What one cycle costs (`bench/cycle_cost.py`)", "", header(cc), "",
                f"numpy op on 1-element arrays (floor): {cc['numpy_op_us']:.2f} us; the four publishes of the "
                f"composed cycle: {cc['publishes_4_us']:.1f} us; the plant's read + write "
                f"({cc['substeps']} RK4 sub-steps): {cc['plant_read_write_us']:.1f} us"
                + (f" (float kernel; the same plant on numpy arrays: {cc['plant_numpy_us']:.1f} us, ratio "
                   f"{cc['plant_ratio_to_numpy']:.2f}; the joint host's own work: {cc['host_us']:.1f} us; the flight "
                   f"recorder's append: {cc['flight_append_us']:.2f} us)" if "plant_numpy_us" in cc else "") + ".",
                *([f"One composed 3 kHz cycle ({cc['composed_3khz']['controller']}, observer on, the publishes every "
                   f"{cc['composed_3khz']['publish_every']}rd cycle): {cc['composed_3khz']['cycle_us']:.1f} us, "
                   f"{100 * cc['composed_3khz']['share_of_period']:.0f} % of the period, measured warm in one "
                   "process (the running node costs more: bench/loop_latency.py)."] if "composed_3khz" in cc else []),
                "",
                "The chain runs in floats for one joint; the last two columns hold it, with the observer, "
                "against the same chain on one-element arrays (`scalar=False`) in the same run.", "",
                "| controller | chain [us] | two per-node chains [us] | ratio | chain + publishes [us] | "
                "passivity observer adds [us] | with the observer, on arrays [us] | ratio to arrays |",
                "|---|---|---|---|---|---|---|---|"]
        for r in cc["chains"]:
            obs = f"{r['observer_us']:.1f} ({r['observer_numpy_ops']:.0f} numpy ops)" if "observer_us" in r else "-"
            arr = (f"{r['chain_with_observer_us']:.1f} vs {r['array_chain_with_observer_us']:.1f} | "
                   f"{r['ratio_to_array_chain']:.2f}") if "array_chain_with_observer_us" in r else "- | -"
            out.append(f"| {r['controller']} | {r['chain_us']:.1f} | {r['two_chains_us']:.1f} | "
                       f"{r['ratio_to_two_chains']:.2f} | {r['chain_us'] + cc['publishes_4_us']:.1f} | {obs} | {arr} |")
        out.append("")
    ac = load("arm_cost.json")
    if ac:
        out += ["## What one cycle of an arm costs (`bench/arm_cost.py`)", "", header(ac), "",
                "Coupled links (`plant.link_dynamics: urdf`): the plant's read + write (RK4 sub-steps, one "
                "Pinocchio `aba` per stage, the per-joint terms in floats) against the same plant on numpy "
                "arrays and against bare `aba` calls, and the controller chain (N joints on arrays, the "
                f"observer on), in one process. numpy op on 7-element arrays: {ac['numpy_op_us']:.2f} us. "
                "Goal for 7 joints at 1 kHz: the whole composed cycle under 50 % of a core.", "",
                "| system | joints | rate [Hz] | sub-steps | plant [us] | plant on numpy [us] | ratio | "
                "one aba [us] | chain [us] | plant + chain [us] | share of the period |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in ac["rows"]:
            out.append(f"| {r['system']} | {r['joints']} | {r['rate_hz']:g} | {r['substeps']} | "
                       f"{r['plant_read_write_us']:.0f} | {r['plant_numpy_us']:.0f} | {r['plant_ratio_to_numpy']:.2f} | "
                       f"{r['aba_us']:.2f} | {r['chain_with_observer_us']:.0f} | {r['plant_and_chain_us']:.0f} | "
                       f"{100 * r['share_of_period']:.0f} % |")
        out.append("")
    lr = load("loop_latency_recorded.json")
    if lr:
        from loop_latency import table
        out += ["## 3 kHz composed, recorded from the control process (`bench/loop_latency.py`)", "", header(lr), "",
                "The flight recorder's row against the same stack unrecorded and the floors of the same run "
                "(columns as above).", "", table(lr["runs"], lr["floor"]), ""]
        fl = {f["name"]: f for f in lr["floor"]}
        for r in lr["runs"]:
            f = fl.get("pacing")
            if f and f["late_fraction"]:
                cpu = max(v for v in r["cpu_percent"].values() if v is not None)
                ok = (r["late_fraction"] <= 1.5 * f["late_fraction"] or r["late_fraction"] <= 0.002) and \
                    not r.get("stalls_over_5ms") and cpu < 50
                out.append(f"* {r['deployment']}: late {100 * r['late_fraction']:.2f} % = "
                           f"{r['late_fraction'] / f['late_fraction']:.1f} x the pacing floor (goal <= 1.5 x or "
                           f"<= 0.2 %), {r.get('stalls_over_5ms')} stalls over 5 ms (goal 0), the control process "
                           f"{cpu:.0f} % of a core (goal < 50 %): {'met' if ok else 'not met'}.")
        out.append("")
    la = load("loop_latency_arm.json")
    if la:
        from loop_latency import table
        out += ["## The 7-joint arm composed at 1 kHz (`bench/loop_latency.py`)", "", header(la), "",
                "`composed_lwr7` (the coupled arm of `config/systems/lwr7.yaml`, its main scenario) against the "
                "single joint composed and the floors of the same run (columns as above). `composed_hardware_arm`: "
                "the same arm over CAN FD, its seven joints at node IDs 1..7 on one bus (`dlr_arm_fd`: one shared "
                "command, seven state frames), the virtual arm in its own process over the rig's Unix datagram "
                "CAN (no bit timing: the row times the two processes, not a bus).", "",
                table(la["runs"], la["floor"]), ""]
        fl = {f["name"]: f for f in la["floor"] if f["rate_hz"] == 1000.0}
        for r in la["runs"]:
            f = fl.get("pacing")
            if r["deployment"] == "composed_lwr7" and f and f["late_fraction"]:
                cpu = max(v for v in r["cpu_percent"].values() if v is not None)
                ok = r["late_fraction"] <= 1.5 * f["late_fraction"] and cpu < 50
                out.append(f"* composed_lwr7: late {100 * r['late_fraction']:.2f} % = "
                           f"{r['late_fraction'] / f['late_fraction']:.1f} x the pacing floor (goal <= 1.5 x), the "
                           f"control process {cpu:.0f} % of a core (goal < 50 %): {'met' if ok else 'not met'}.")
        out.append("")
    lf = load("loop_latency_fd.json")
    if lf:
        from loop_latency import table
        out += ["## 3 kHz over CAN FD, the virtual joint in its own process (`bench/loop_latency.py`)", "",
                header(lf), "",
                "`composed_hardware_fd` (`dlr_bench_fd`: the command as the sync, one 24-byte state frame) against "
                "`composed_hardware_process` (`dlr_bench`), both over the rig's Unix datagram CAN, "
                "`composed_hardware_udp` (`dlr_bench` over udp_multicast) and the floors of the same run (columns "
                "as above; these buses have no bit timing, so the rows time the two processes' CAN I/O).",
                "", table(lf["runs"], lf["floor"]), ""]
        fl = {f["name"]: f for f in lf["floor"]}
        for r in lf["runs"]:
            f = fl.get("pacing")
            if r["deployment"] == "composed_hardware_fd" and f and f["late_fraction"]:
                cpu = (r["cpu_percent"] or {}).get("stack")
                ok = (r["missing_fraction"] or 0) <= 0.01 and r["late_fraction"] <= 2 * f["late_fraction"] and \
                    not r.get("stalls_over_5ms") and cpu is not None and cpu < 40
                out.append(f"* composed_hardware_fd at {r['rate_hz']:g} Hz: missing {100 * r['missing_fraction']:.1f} % "
                           f"(goal <= 1 %; cycles without a state {r.get('no_state')} of {r.get('cycles')}, ticks "
                           f"skipped {r.get('missed_ticks')}), late {r['late_fraction'] / f['late_fraction']:.1f} x the "
                           f"pacing floor (goal <= 2 x), {r.get('stalls_over_5ms')} stalls over 5 ms (goal 0), the "
                           f"hardware host {fmt_cpu(cpu)} of a core (goal < 40 %): {'met' if ok else 'not met'}.")
        out.append("")
    ce = load("can_echo.json")
    if ce:
        out += ["## The floor of a device in another process: a bare echo over the rig's CAN (`bench/can_echo.py`)",
                "", header(ce), "",
                "One CAN FD frame per tick on the stack's pacer, answered at once by a child process that does "
                "nothing else, the answer waited for until 0.6 of the period after the tick (the hardware host's "
                "receive window); `busy`: extra spinning processes. A tick skipped by a late wake counts as "
                "missing, as in the host's account.", "",
                "| rate | echo | busy | missing | skipped ticks | RTT p50 / p99 / max [us] |",
                "|---|---|---|---|---|---|"]
        for r in ce["runs"]:
            out.append(f"| {r['rate_hz']:g} Hz | {r.get('device', 'python')} | {r['busy']} | "
                       f"{100 * r['missing_fraction']:.2f} % | "
                       f"{r['skipped_ticks']} of {r['ticks']} | {r['rtt_p50_us']:.0f} / {r['rtt_p99_us']:.0f} / "
                       f"{r['rtt_max_us']:.0f} |")
        worst = max(r["missing_fraction"] for r in ce["runs"])
        out += ["", f"In this run the echo missed at most {100 * worst:.1f} % of the ticks (the skipped ones are the "
                    "sender's own late wakes); where `composed_hardware_fd` misses far more, most of them are the hardware host's and the virtual joint's own work, not the "
                    "machine's (goal: at most 1 % at 3 kHz).", ""]
    lc = load("loop_latency_cia402.json")
    if lc:
        from loop_latency import table
        out += ["## 1 kHz with the virtual CiA 402 drive in its own process (`bench/loop_latency.py`)", "",
                header(lc), "",
                "`composed_hardware_cia402` (`cia402_cst`: SYNC, RPDO1 and four TPDOs, the drive brought up over SDO "
                "before the first cycle) against `composed_hardware_process` (`dlr_bench`), both over the rig's Unix "
                "datagram CAN, and the floors of the same run (columns as above).", "",
                table(lc["runs"], lc["floor"]), ""]
    dm = load("demo.json")
    if dm:
        cpu = max(v for v in dm["cpu_percent"].values() if v is not None)
        ok = (dm["late_fraction"] or 0) <= 0.01 and cpu < 50
        out += ["## `make demo`'s run (`bench/demo.py`)", "", header(dm), "",
                f"The main scenario at 3 kHz, composed, recorded from the control process: {dm['cycles']} cycles, "
                f"late {100 * (dm['late_fraction'] or 0):.2f} % (the pacing floor of the same run: "
                f"{100 * dm['floor_late_fraction']:.3f} %), {dm['stalls_over_5ms']} stalls over 5 ms, the control "
                f"process {cpu:.0f} % of a core; the bag holds {dm['recorded'].get('/svea/joint_states')} states "
                f"(ring drops: {dm['flight'].get('dropped_ring_full')}). Goal: late <= 1 %, plant, chain, publishes "
                f"and recording under 50 % of a core: {'met' if ok else 'not met'}.", ""]
    sk = load("soak.json")
    if sk:
        rss = ", ".join(f"{k} {v:.1f} MB" for k, v in sk["rss_growth_mb"].items() if v is not None)
        fmt = lambda x: "n/a" if x is None else f"{100 * x:.2f} %"  # noqa: E731
        out += ["## Soak (`bench/soak.py`, `make soak`)", "", header(sk), "",
                f"{sk['minutes']:g} minutes of the main scenario repeated at 3 kHz (composed, recorded), "
                f"{sk['wall_s'] / 60:.1f} min wall: watchdog trips {sk['watchdog_trips']}; wake-late fraction "
                f"first window {fmt(sk['late_fraction_first_window'])}, last {fmt(sk['late_fraction_last_window'])}; "
                f"RSS growth {rss}; joint_states recorded {sk['joint_states_recorded']} of "
                f"{sk['joint_cycles']} cycles; shared memory left: {len(sk['shm_left'])}.", "",
                "Checks: " + ", ".join(f"{k} {'ok' if v else 'FAILED'}" for k, v in sk["checks"].items()) + ".", ""]
    ms = load("map_speed.json")
    if ms:
        b = ms["baseline"]
        out += ["## Stability map (`bench/map_speed.py`, `svea-sim map`)", "", header(ms), "",
                f"{ms['cells']} cells of {ms['duration_s']:g} s each: the map in {ms['map_s']:.1f} s; the per-cell "
                f"baseline ({b['method']}, rtol {b['rtol']:g}, atol {b['atol']:g}, decayed below "
                f"{b['floor']:g} of the peak counts as decayed) timed on {b['cells_timed']} cells "
                f"({b['seconds_timed']:.1f} s) and extrapolated to {b['extrapolated_s']:.0f} s: ratio "
                f"**{ms['ratio']:.0f}x** (goal 20x); verdicts agree on {b['verdicts_agree']} timed cells.", ""]
    for name, title in (("sweep_speed.json", "Fig. 9 sweep (`bench/sweep_speed.py`)"),
                        ("recorder.json", "Recorder throughput (`bench/recorder_throughput.py`)")):
        d = load(name)
        if d:
            out += [f"## {title}", "", "```json", json.dumps({k: v for k, v in d.items() if k != "machine"},
                                                             indent=1)[:3000], "```", ""]
    (HERE / "README.md").write_text("\n".join(out))
    print(f"wrote {HERE / 'README.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
