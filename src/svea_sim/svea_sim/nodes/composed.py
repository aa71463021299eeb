"""The plant, torque and impedance nodes composed in one process on one executor
(``svea-bringup --composed``).  With ``trigger: direct`` on all three, the cycle's
data path is in-process calls (plant -> impedance -> torque -> plant, as a
controller manager runs its controllers) instead of DDS; parameters, services,
diagnostics and all topics stay as they are."""

from __future__ import annotations

import sys
from typing import Sequence

import rclpy

from svea_control.nodes.common import init, spin_nodes
from svea_control.nodes.impedance_controller import ImpedanceControllerNode
from svea_control.nodes.torque_controller import TorqueControllerNode

from .plant import PlantNode


def main(args: Sequence[str] | None = None) -> int:
    init(args)
    try:
        nodes = [TorqueControllerNode(), ImpedanceControllerNode(), PlantNode()]
    except Exception as exc:  # noqa: BLE001 - a bad parameter ends the process with its reason
        print(f"error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    torque, impedance, plant = nodes
    if plant.get_parameter("trigger").value == "direct":
        plant.attach(impedance, torque)
        plant.start_direct()
    executor = nodes[0].get_parameter("executor").value
    # closed in this order at shutdown: the plant first, so that its cycle thread has
    # stopped calling the controllers before they are destroyed
    return spin_nodes([plant, torque, impedance], executor)


if __name__ == "__main__":
    raise SystemExit(main())
