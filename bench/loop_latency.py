#!/usr/bin/env python3
"""How fast the loop closes: the plant in realtime mode with the real torque and
impedance nodes, at 1 kHz and 3 kHz, in three deployments, with a bare rclpy
ping-pong between two processes measured in the same run as the floor.

Deployments:

* ``separate`` -- plant, torque and impedance nodes in three processes (DDS);
* ``separate_at_tick`` -- the same, with the plant integrating each period at the
  tick before it publishes (``integrate_on_answer: false``): the baseline for the
  plant's integrate-on-answer;
* ``composed`` -- the three nodes in one process on one executor (still DDS);
* ``direct``   -- composed, and the cycle's data path is in-process calls
  (plant -> impedance -> torque -> plant, as a controller manager runs
  controllers); parameters, services, diagnostics and topics unchanged;
* ``direct_fifo`` -- direct, with the cycle thread on SCHED_FIFO 80.

For each: state-to-command latency p50/p99/max, late and missing fractions (from
the plant's own accounting), and CPU per process.  Results go to JSON and a
Markdown table.

    python bench/loop_latency.py [--seconds 10] [--rates 1000,3000] [--json bench/results/loop_latency.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import pingpong  # noqa: E402

from svea_sim.bringup import RunConfig, run  # noqa: E402

CONTROLLER = {500.0: "sim_svea_tc_df_500hz", 1000.0: "sim_svea_tc_df_1khz", 3000.0: "sim_svea_tc_df"}
DEPLOYMENTS = {"separate": dict(composed=False, direct=False),
               # baseline in the same run: the plant integrates at the tick, before it publishes
               "separate_at_tick": dict(composed=False, direct=False, extra={"plant": {"integrate_on_answer": False}}),
               "composed": dict(composed=True, direct=False),
               "direct": dict(composed=True, direct=True),
               "direct_fifo": dict(composed=True, direct=True, rt_priority=80)}


def one(rate: float, dep: str, seconds: float, out: Path) -> dict:
    cfg = RunConfig(mode="realtime", rate_hz=rate, controller=CONTROLLER[rate], duration=seconds, record=False, mcap=False,
                    out=out / f"{dep}_{int(rate)}", **DEPLOYMENTS[dep])
    s = run(cfg, log=lambda *_: None)
    p = s.get("nodes", {}).get("/svea/plant", {})
    return {"deployment": dep, "rate_hz": rate, "completed": s["completed"], "clean_shutdown": s["clean_shutdown"],
            "cycles": p.get("cycles"), "latency_p50_us": p.get("latency_p50_us"),
            "latency_p99_us": p.get("latency_p99_us"), "latency_max_us": p.get("latency_max_us"),
            "late_fraction": p.get("late_fraction"), "missing_fraction": p.get("missing_fraction"),
            "watchdog_trips": p.get("watchdog_trips"), "overruns": p.get("overruns"), "cpu_percent": s["cpu_percent"]}


def fmt(v, scale=1.0, digits=0):
    return "-" if v is None else f"{v * scale:.{digits}f}"


def table(rows: list[dict], floor: list[dict]) -> str:
    lines = ["| rate | deployment | p50 [us] | p99 [us] | max [us] | late | missing | CPU |",
             "|---|---|---|---|---|---|---|---|"]
    for f in floor:
        lines.append(f"| {f['rate_hz']:g} Hz | ping-pong floor (RTT) | {fmt(f['rtt_p50_us'])} | {fmt(f['rtt_p99_us'])} |"
                     f" {fmt(f['rtt_max_us'])} | {fmt(f['late_fraction'], 100, 2)} % | "
                     f"{fmt(f['missing_fraction'], 100, 2)} % | |")
    for r in rows:
        cpu = ", ".join(f"{k} {v:.0f} %" for k, v in r["cpu_percent"].items() if v is not None)
        lines.append(f"| {r['rate_hz']:g} Hz | {r['deployment']} | {fmt(r['latency_p50_us'])} | "
                     f"{fmt(r['latency_p99_us'])} | {fmt(r['latency_max_us'])} | {fmt(r['late_fraction'], 100, 2)} % | "
                     f"{fmt(r['missing_fraction'], 100, 2)} % | {cpu} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="scenario seconds per configuration")
    ap.add_argument("--rates", default="1000,3000")
    ap.add_argument("--deployments", default=",".join(DEPLOYMENTS))
    ap.add_argument("--json", default=str(HERE / "results" / "loop_latency.json"))
    ap.add_argument("--out", default="runs/bench_loop")
    a = ap.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(60 + os.getpid() % 30))
    rates = [float(r) for r in a.rates.split(",")]
    t0 = time.monotonic()
    load0 = os.getloadavg()
    floor = [dict(pingpong.run(r, min(a.seconds, 5.0)), rate_hz=r) for r in rates]
    rows = [one(r, d, a.seconds, Path(a.out)) for r in rates for d in a.deployments.split(",")]
    res = {"benchmark": "loop_latency", "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                                                    "python": platform.python_version()},
           "load_average": {"start": load0, "end": os.getloadavg()}, "seconds": a.seconds,
           "floor": floor, "runs": rows, "wall_s": time.monotonic() - t0}
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    print(table(rows, floor))
    print(f"load average {load0} -> {os.getloadavg()}; wrote {a.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
