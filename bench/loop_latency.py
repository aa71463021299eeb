#!/usr/bin/env python3
"""How fast the loop closes: the real graph in realtime mode at 3 kHz and 1 kHz, in
its deployments, against floors measured in the same run.

Floors:

* ``pacing`` / ``pacing_fifo`` -- a bare loop on the stack's pacer, no work
  (bench/pacing.py), default scheduling / SCHED_FIFO 80;
* ``pingpong`` -- a bare rclpy state->reply loop between two processes (bench/pingpong.py).

Deployments (svea-bringup ``--deployment``):

* ``composed`` -- ``control_node``: the simulated plant and both controllers in one
  process, one cycle; ``composed_fifo`` the same with the cycle thread on SCHED_FIFO 80;
  ``composed_recorded`` the same recorded, as ``make demo`` runs it (the flight recorder in
  the control process, every cycle to the bag);
* ``composed_hardware`` -- the CAN hardware node with both controllers in its cycle and
  the virtual joint on python-can's virtual bus, one process (``hardware_sim --composed``);
* ``composed_hardware_in_thread`` -- the same, the virtual joint answering inside the hardware
  node's send() (``svea_sim.device_bus``): a joint that answers at once, so that the row times
  the host side of the CAN path (codec, exchange, controllers) -- and the device's RK4;
* ``composed_hardware_process`` -- ``control_node`` (joint: can) with the virtual joint in a
  process of its own, as the joint is another device on the robot, over the rig's Unix
  datagram CAN (``svea_sim.unix_bus``); ``composed_hardware_fd`` the same on CAN FD (the
  ``dlr_bench_fd`` profile); ``composed_hardware_udp`` over python-can's udp_multicast (a
  cross-check; the bring-up runs inside ``unshare -n``, loopback only);
  ``composed_hardware_cia402`` the virtual CiA 402 drive (``cia402_cst``: SYNC, one RPDO,
  four TPDOs on classic CAN, brought up over SDO first), at 1 kHz only (at 3 kHz its
  frames would take 183 % of the 1 Mbit/s bus);
* ``composed_lwr7`` -- ``composed`` on the 7-joint arm (``lwr7``: coupled links through
  Pinocchio, 7 JointState entries a message), its main scenario, at 1 kHz only;
  ``composed_hardware_arm`` the same arm over CAN FD, its seven joints at node IDs 1..7 on one
  bus (``dlr_arm_fd``: one shared command, seven state frames), the virtual arm in a process
  of its own over the rig's Unix datagram CAN, at 1 kHz only;
* ``split`` -- the plant and the torque loop in one cycle, the impedance node in its own
  process (tau_d by topic);
* ``separate`` -- plant, torque and impedance nodes in three processes over DDS.

Per row: late (separate: commands later than a period, from the joint's command
account; otherwise the joint's cycle waking more than a period late, as for the pacing
floor) and missing fractions, cycle wake-up jitter p50/p99/p99.9/max, state-to-command
latency p50/p99, stalls over 5 ms, CPU per process.  JSON (``floor`` and ``runs``) and a Markdown table.

    python bench/loop_latency.py [--seconds 30] [--rates 3000,1000] [--json bench/results/loop_latency.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import pacing  # noqa: E402
import pingpong  # noqa: E402

from svea_sim.bringup import RunConfig, run  # noqa: E402

CONTROLLER = {500.0: "sim_svea_tc_df_500hz", 1000.0: "sim_svea_tc_df_1khz", 3000.0: "sim_svea_tc_df"}
DEPLOYMENTS = {"composed": dict(deployment="composed"),
               "composed_recorded": dict(deployment="composed", mcap=True),
               "composed_fifo": dict(deployment="composed", rt_priority=80),
               "composed_hardware": dict(deployment="composed", hardware=True),
               "composed_hardware_in_thread": dict(deployment="composed", hardware=True, device_in_thread=True),
               "composed_hardware_process": dict(deployment="composed", hardware=True, joint_process=True),
               "composed_hardware_udp": dict(deployment="composed", hardware=True, joint_process=True,
                                             joint_transport="udp_multicast"),
               "composed_hardware_fd": dict(deployment="composed", hardware=True, joint_process=True,
                                            can_profile="dlr_bench_fd"),
               "composed_hardware_cia402": dict(deployment="composed", hardware=True, joint_process=True,
                                                can_profile="cia402_cst", rates=(1000.0,)),
               "composed_lwr7": dict(deployment="composed", system="lwr7", scenario="lwr7_main", rates=(1000.0,)),
               "composed_hardware_arm": dict(deployment="composed", hardware=True, joint_process=True,
                                             can_profile="dlr_arm_fd", system="lwr7", scenario="lwr7_main",
                                             rates=(1000.0,)),
               "split": dict(deployment="split"),
               "separate": dict(deployment="separate")}
NETNS = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$@\""
JOINT = {False: "/svea/plant", True: "/svea/hardware"}
KEYS = ("cycles", "late_fraction", "wake_late_fraction", "missing_fraction", "jitter_p50_us", "jitter_p99_us", "jitter_p999_us",
        "jitter_max_us", "latency_p50_us", "latency_p99_us", "latency_max_us", "stalls_over_5ms",
        "watchdog_trips", "overruns", "no_state", "missed_ticks")


def one(rate: float, dep: str, seconds: float, out: Path) -> dict:
    spec = {k: v for k, v in DEPLOYMENTS[dep].items() if k != "rates"}
    where = out / f"{dep}_{int(rate)}"
    if spec.get("joint_process"):
        transport = spec.get("joint_transport", "unix")
        cmd = [sys.executable, "-m", "svea_sim.bringup", "--hardware", "--joint-process", "--joint-transport",
               transport, "--can-profile", spec.get("can_profile", "dlr_bench"), "--rate", str(rate),
               "--controller", CONTROLLER[rate], "--duration", str(seconds),
               "--no-record", "--no-mcap", "--out", str(where)]
        for key in ("system", "scenario"):
            if key in spec:
                cmd += [f"--{key}", spec[key]]
        if transport == "udp_multicast":   # it binds every interface: only in a private network namespace
            cmd = ["unshare", "-n", "sh", "-c", NETNS, "sh", *cmd]
        subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=dict(os.environ))
        s = json.loads((where / "summary.json").read_text())
    else:
        cfg = RunConfig(mode="realtime", rate_hz=rate, controller=CONTROLLER[rate], duration=seconds,
                        out=where, **{"record": False, "mcap": False, **spec})
        s = run(cfg, log=lambda *_: None)
    p = s.get("nodes", {}).get(JOINT[bool(spec.get("hardware"))], {})
    row = {"deployment": dep, "rate_hz": rate, "completed": s["completed"], "clean_shutdown": s["clean_shutdown"],
           **{k: p.get(k) for k in KEYS}, "cpu_percent": s["cpu_percent"]}
    if dep != "separate":
        # the joint's own cycle closes the loop: late is the cycle waking more than a period
        # late (the pacer's count, as for the floor); the command account counts every
        # in-process answer as on time
        row["command_late_fraction"] = row["late_fraction"]
        row["late_fraction"] = row.pop("wake_late_fraction")
    else:
        row.pop("wake_late_fraction")
    rec = s.get("nodes", {}).get("/svea/recorder", {})
    if rec:
        fl = rec.get("flight", {})
        row["recorded"] = {"cycles": fl.get("cycles"), "dropped_ring_full": fl.get("dropped_ring_full"),
                           "messages": rec.get("messages"), "error": rec.get("error")}
    tq = s.get("nodes", {}).get("/svea/torque_controller", {})
    if dep == "split":
        row["tau_d_age_p99_cycles"] = tq.get("tau_d_age_p99")
    return row


def fmt(v, scale=1.0, digits=0):
    return "-" if v is None else f"{v * scale:.{digits}f}"


def table(rows: list[dict], floor: list[dict]) -> str:
    lines = ["| rate | row | late | missing | jitter p50/p99/p99.9/max [us] | latency p50/p99 [us] | stalls > 5 ms | CPU |",
             "|---|---|---|---|---|---|---|---|"]
    for f in floor:
        if f["name"] == "pingpong":
            lines.append(f"| {f['rate_hz']:g} Hz | floor: pingpong (RTT) | {fmt(f['late_fraction'], 100, 2)} % | "
                         f"{fmt(f['missing_fraction'], 100, 2)} % | | {fmt(f['rtt_p50_us'])} / {fmt(f['rtt_p99_us'])} "
                         f"| | |")
        else:
            lines.append(f"| {f['rate_hz']:g} Hz | floor: {f['name']} | {fmt(f['late_fraction'], 100, 2)} % | | "
                         f"{fmt(f['jitter_p50_us'])} / {fmt(f['jitter_p99_us'])} / {fmt(f['jitter_p999_us'])} / "
                         f"{fmt(f['jitter_max_us'])} | | {f['stalls_over_5ms']} | {fmt(f['cpu_percent'])} % |")
    for r in rows:
        cpu = ", ".join(f"{k} {v:.0f} %" for k, v in r["cpu_percent"].items() if v is not None)
        name = r["deployment"] + (f" (tau_d age p99 {fmt(r.get('tau_d_age_p99_cycles'))} cycles)"
                                  if r["deployment"] == "split" else "")
        lines.append(f"| {r['rate_hz']:g} Hz | {name} | {fmt(r['late_fraction'], 100, 2)} % | "
                     f"{fmt(r['missing_fraction'], 100, 2)} % | {fmt(r['jitter_p50_us'])} / {fmt(r['jitter_p99_us'])} / "
                     f"{fmt(r['jitter_p999_us'])} / {fmt(r['jitter_max_us'])} | {fmt(r['latency_p50_us'])} / "
                     f"{fmt(r['latency_p99_us'])} | {fmt(r['stalls_over_5ms'])} | {cpu} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds per row")
    ap.add_argument("--rates", default="3000,1000")
    ap.add_argument("--deployments", default=",".join(DEPLOYMENTS))
    ap.add_argument("--json", default=str(HERE / "results" / "loop_latency.json"))
    ap.add_argument("--out", default="runs/bench_loop")
    a = ap.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    os.environ["ROS_DOMAIN_ID"] = str(60 + os.getpid() % 30)   # a domain of this run's own
    rates = [float(r) for r in a.rates.split(",")]
    t0 = time.monotonic()
    load0 = os.getloadavg()
    floor = []
    for r in rates:
        floor.append(dict(pacing.run(r, a.seconds), name="pacing", rate_hz=r))
        floor.append(dict(pacing.run(r, a.seconds, rt_priority=80), name="pacing_fifo", rate_hz=r))
        floor.append(dict(pingpong.run(r, min(a.seconds, 10.0)), name="pingpong", rate_hz=r))
    rows = [one(r, d, a.seconds, Path(a.out)) for r in rates for d in a.deployments.split(",")
            if r in DEPLOYMENTS[d].get("rates", (r,))]
    res = {"benchmark": "loop_latency", "command": " ".join(["python", *sys.argv]),
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()},
           "load_average": {"start": load0, "end": os.getloadavg()}, "seconds": a.seconds,
           "floor": floor, "runs": rows, "wall_s": time.monotonic() - t0}
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    print(table(rows, floor))
    print(f"load average {load0} -> {os.getloadavg()}; wrote {a.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
