#!/usr/bin/env python3
"""The floor of a CAN joint in another process: a bare echo over the rig's CAN.

The parent sends one CAN FD frame per tick on the stack's pacer (as the hardware host
sends its command-as-sync) and waits for the answer until ``rx_budget`` of the period
after the tick (the host's receive window); a child process on the same bus answers each
frame at once with one frame (no plant, no codec).  The share of ticks answered within
the window, skipped ticks and the round-trip percentiles are what any device in a
separate Python process can do on this machine: the hardware host's missing states in
``bench/loop_latency.py``'s ``composed_hardware_fd`` row cannot be fewer than this
floor's, in the same load.

    python bench/can_echo.py [--rate 3000] [--seconds 15] [--interface unix_dgram] [--busy 0]
        [--json bench/results/can_echo.json]

``--busy N`` keeps N extra processes spinning meanwhile (the load the control stack puts on
the other core).  ``--devices python,c``: the echo in Python (python-can's bus, as the
virtual joint) and in C (``bench/c/can_echo.c``, built with ``cc`` into a temporary folder;
what a device that is not Python answers in, e.g. a joint module's firmware behind
SocketCAN): over unix_dgram only.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import can

HERE = Path(__file__).resolve().parent


def _bus(interface: str, channel: str) -> can.BusABC:
    return can.Bus(interface=interface, channel=channel, fd=True)


def _echo(interface: str, channel: str, ready, stop) -> None:
    bus = _bus(interface, channel)
    ready.set()
    reply = can.Message(arbitration_id=0x181, data=bytes(24), is_fd=True, bitrate_switch=True, is_extended_id=False)
    while not stop.is_set():
        msg = bus.recv(timeout=0.05)
        if msg is not None and msg.arbitration_id == 0x101:
            reply.data[:4] = msg.data[:4]
            bus.send(reply)
    bus.shutdown()


def _spin(stop) -> None:
    while not stop.is_set():
        pass


def build_c() -> str | None:
    """The C echo's executable (None without a C compiler)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None
    exe = os.path.join(tempfile.mkdtemp(prefix="svea-echo-c-"), "can_echo")
    subprocess.run([cc, "-O2", "-o", exe, str(HERE / "c" / "can_echo.c")], check=True)
    return exe


def run(rate: float, seconds: float, interface: str = "unix_dgram", rx_budget: float = 0.6, busy: int = 0,
        c_echo: str | None = None) -> dict:
    """One run; the floor's numbers (see the module docstring); ``c_echo``: the C echo's
    executable instead of the Python one."""
    from svea_control.runtime.pacer import Pacer

    channel = tempfile.mkdtemp(prefix="svea-echo-", dir="/tmp")
    ctx = mp.get_context("spawn")
    ready, stop = ctx.Event(), ctx.Event()
    if c_echo is None:
        child = ctx.Process(target=_echo, args=(interface, channel, ready, stop), daemon=True)
        child.start()
    else:
        child = subprocess.Popen([c_echo, channel])
        ready.set()
    spinners = [ctx.Process(target=_spin, args=(stop,), daemon=True) for _ in range(busy)]
    for s in spinners:
        s.start()
    bus = _bus(interface, channel)
    try:
        ready.wait(20.0)
        time.sleep(0.5)      # the unix bus finds its peer within its refresh period
        T = 1.0 / rate
        pacer = Pacer(rate)
        pacer.start()
        msg = can.Message(arbitration_id=0x101, data=bytes(8), is_fd=True, bitrate_switch=True, is_extended_id=False)
        answered = late = ticks = 0
        rtt = []
        t_end = time.monotonic() + seconds
        k = 0
        while time.monotonic() < t_end:
            pacer.wait()
            t_tick = pacer.t_next
            ticks += 1 + pacer.missed
            k += 1
            msg.data[:4] = k.to_bytes(4, "little")
            t0 = time.monotonic()
            bus.send(msg)
            deadline = t_tick + rx_budget * T
            got = False
            while True:
                r = bus.recv(timeout=max(0.0, deadline - time.monotonic()))
                if r is None:
                    break
                if int.from_bytes(r.data[:4], "little") == k:
                    got = True
                    rtt.append(time.monotonic() - t0)
                    break
            if got:
                answered += 1
            else:
                late += 1
        pacer.stop()
    finally:
        stop.set()
        if c_echo is None:
            child.join(5.0)
        else:
            child.terminate()
            child.wait(5.0)
        for s in spinners:
            s.join(5.0)
        bus.shutdown()
    rtt.sort()

    def pct(p: float) -> float | None:
        return rtt[min(len(rtt) - 1, int(p * len(rtt)))] * 1e6 if rtt else None

    return {"rate_hz": rate, "interface": interface, "device": "c" if c_echo else "python", "rx_budget": rx_budget,
            "busy": busy, "ticks": ticks,
            "cycles": answered + late, "answered_in_window": answered,
            "missing_fraction": 1.0 - answered / ticks if ticks else None,
            "skipped_ticks": ticks - answered - late, "rtt_p50_us": pct(0.5), "rtt_p99_us": pct(0.99),
            "rtt_max_us": pct(1.0)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=3000.0)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--interface", default="unix_dgram")
    ap.add_argument("--busy", default="0,1", help="extra spinning processes, one run each (comma separated)")
    ap.add_argument("--devices", default="python,c", help="the echo's language(s): python, c")
    ap.add_argument("--json", default=str(HERE / "results" / "can_echo.json"))
    a = ap.parse_args()
    load0 = os.getloadavg()
    devices = a.devices.split(",")
    exe = build_c() if "c" in devices and a.interface == "unix_dgram" else None
    runs = [run(a.rate, a.seconds, a.interface, busy=int(b), c_echo=exe if d == "c" else None)
            for d in devices if d == "python" or exe for b in a.busy.split(",")]
    res = {"benchmark": "can_echo", "command": " ".join(["python", *sys.argv]),
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()},
           "load_average": {"start": load0, "end": os.getloadavg()}, "runs": runs}
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    for r in runs:
        print(f"{r['rate_hz']:g} Hz over {r['interface']}, {r['device']} echo, {r['busy']} busy: missing {100 * r['missing_fraction']:.2f} % "
              f"(answered {r['answered_in_window']} of {r['ticks']} ticks, {r['skipped_ticks']} skipped), "
              f"RTT p50 {r['rtt_p50_us']:.0f} us, p99 {r['rtt_p99_us']:.0f} us, max {r['rtt_max_us']:.0f} us")
    print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
