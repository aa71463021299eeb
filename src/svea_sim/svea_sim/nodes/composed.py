"""The plant, torque and impedance nodes composed in one process on one executor
(the deployment ``svea-bringup --composed`` compares with separate processes)."""

from __future__ import annotations

import sys
from typing import Sequence

import rclpy

from svea_control.nodes.common import spin_nodes
from svea_control.nodes.impedance_controller import ImpedanceControllerNode
from svea_control.nodes.torque_controller import TorqueControllerNode

from .plant import PlantNode


def main(args: Sequence[str] | None = None) -> int:
    rclpy.init(args=list(sys.argv if args is None else args))
    try:
        nodes = [TorqueControllerNode(), ImpedanceControllerNode(), PlantNode()]
    except Exception as exc:  # noqa: BLE001 - a bad parameter ends the process with its reason
        print(f"error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = nodes[0].get_parameter("executor").value
    return spin_nodes(nodes, executor)


if __name__ == "__main__":
    raise SystemExit(main())
