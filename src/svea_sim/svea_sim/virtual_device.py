"""The virtual joint in a process of its own (``python -m svea_sim.virtual_device``, the
``virtual_joint`` command), and the device side that a profile asks for
(:func:`make_virtual_joint`): the CiA 402 drive for a CANopen profile, else the profile's
own device (:class:`~.virtual_joint.VirtualJoint`)."""

from __future__ import annotations

import threading

import can

from svea_control.hal.bus_open import open_bus
from svea_control.hal.profile import CanProfile

from .bench_model import BenchParams
from .cia402_drive import Cia402VirtualJoint
from .plant import PlantParams
from .virtual_arm import VirtualArm
from .virtual_joint import VirtualJoint


def make_virtual_joint(bus: can.BusABC, profile: CanProfile, *args: object, **kwargs: object) -> VirtualJoint:
    """The device side of ``profile``: a CiA 402 drive on ``canopen``'s local node for a
    CANopen profile (:class:`~.cia402_drive.Cia402VirtualJoint`), else the profile's own."""
    if profile.canopen is not None:
        return Cia402VirtualJoint(bus, profile, *args, **kwargs)
    return VirtualJoint(bus, profile, *args, **kwargs)


def _positions(text: str) -> list[float]:
    """``--q0``: comma-separated finite numbers."""
    import argparse
    import math
    try:
        out = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None
    if not out or not all(math.isfinite(x) for x in out):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m svea_sim.virtual_device``: the device side on any python-can bus, in a
    process of its own, until SIGINT/SIGTERM (e.g. ``--interface udp_multicast`` inside
    ``unshare -n`` to test the HAL across processes on loopback only)."""
    import signal

    from svea_control.core.config import load_system, resolve_config
    from svea_control.hal.profile import load_profile

    from svea_control.argtypes import parse_args, parser, positive
    from svea_control.core import ConfigError

    p = parser("virtual_joint", main.__doc__.split("\n\n")[0],
               examples=("virtual_joint --interface udp_multicast --rate 500   (inside unshare -n, loopback only)",),
               exit_codes="0 stopped by SIGINT/SIGTERM; 2 bad input (profile, system, or a bus that cannot be "
                          "opened)")
    p.add_argument("--interface", default="udp_multicast", help="python-can interface of the bus")
    p.add_argument("--channel", default="239.74.163.2", help="python-can channel")
    p.add_argument("--profile", default="dlr_bench", help="CAN profile (path or name under config/can)")
    p.add_argument("--system", default="table2_svea", help="system YAML (path or name under config/systems)")
    p.add_argument("--rate", type=positive, default=500.0, help="the host's cycle rate [Hz]")
    p.add_argument("--q0", type=_positions, default=[0.0], help="initial link position [rad]; an arm: one per "
                                                                 "joint, comma-separated, or one for all")
    p.add_argument("--node-ids", default="", help="an arm: each joint's node ID, comma-separated (default: the "
                                                  "profile's node_id, then the IDs after it)")
    a = parse_args(p, argv)
    try:
        system = load_system(resolve_config(a.system, "systems"))
        profile = load_profile(resolve_config(a.profile, "can"))
        q0 = a.q0 * system.n if len(a.q0) == 1 else a.q0
        if len(q0) != system.n:
            raise ValueError(f"--q0: {len(q0)} positions for the {system.n} joints of {a.system}")
        ids = [int(x) for x in a.node_ids.split(",") if x.strip()] or [profile.node_id + i for i in range(system.n)]
        if len(ids) != system.n:
            raise ValueError(f"--node-ids: {len(ids)} IDs for the {system.n} joints of {a.system}")
        bus = open_bus(a.interface, a.channel, profile)
        if system.n == 1:
            plant = PlantParams.from_dict(system.plant, 1)
            bench = BenchParams.from_dict(system.bench, 1, plant.F_c)
            joint = make_virtual_joint(bus, profile.for_node(ids[0]), system.actuator, plant, a.rate, q0=q0[0],
                                       bench=bench)
        else:
            joint = VirtualArm(bus, [profile.for_node(i) for i in ids], system.joint_names, system.actuator,
                               PlantParams.from_system(system), a.rate, q0=q0)
    except (ConfigError, OSError, can.CanError, ValueError) as exc:
        p.exit(2, f"virtual_joint: error: {exc}\n")
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    joint.start()
    joints = "" if system.n == 1 else f" ({system.n} joints at nodes {', '.join(map(str, ids))})"
    print(f"virtual joint: {profile.name}{joints} on {a.interface}:{a.channel} at {a.rate:g} Hz", flush=True)
    while not stop.wait(0.1):
        pass
    joint.stop()
    bus.shutdown()
    print(f"virtual joint: {joint.syncs} syncs, {joint.sent} frames sent", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
