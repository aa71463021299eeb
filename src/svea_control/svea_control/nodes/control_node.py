"""``control_node``: the one real-time control process -- the joint and both
controllers, chained in one cycle (the controller-manager model).

    ros2 run svea_control control_node --ros-args --params-file config/....yaml

Hosts three nodes on one executor: the joint (``joint: sim`` the simulated plant
of svea_sim, ``joint: can`` the CAN hardware node), ``torque_controller`` and
``impedance_controller``.  The joint node's cycle thread runs
:class:`~svea_control.runtime.ControlCycle` -- read, signal chain, (6), the torque
law, write -- and publishes ``joint_states``, ``motor_states``, ``tau_d`` and
``motor_torque_cmd`` every cycle for the recorder.  Each controller stays a ROS
node with its own parameters, services and diagnostics (``ros2 param set
/svea/torque_controller sigma "[25.0]"`` works as with separate processes); gain
changes reach the cycle at its next boundary under a lock.

The joint implementations are plugins (entry-point group ``svea_control.joints``,
as ros2_control loads hardware interfaces through pluginlib): svea_control ships
``can``, svea_sim adds ``sim``.
"""

from __future__ import annotations

import sys
from importlib.metadata import entry_points
from typing import Any, Sequence

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from svea_msgs_py import topics

from .common import declare, init, spin_nodes
from .impedance_controller import ImpedanceControllerNode
from .torque_controller import TorqueControllerNode

JOINT_GROUP = "svea_control.joints"
BUILTIN_JOINTS = {"can": "svea_control.nodes.hardware:HardwareNode"}
DIRECT = [Parameter("trigger", value="direct")]


def joint_plugins() -> dict[str, str]:
    """Joint name -> ``module:Class`` of every installed joint plugin."""
    found = dict(BUILTIN_JOINTS)
    for ep in entry_points(group=JOINT_GROUP):
        found[ep.name] = ep.value
    return found


def load_joint(name: str) -> type:
    """The node class of joint plugin ``name``; ValueError naming what is installed."""
    plugins = joint_plugins()
    if name not in plugins:
        raise ValueError(f"joint: unknown {name!r}; installed: {', '.join(sorted(plugins))} "
                         f"(``sim`` comes with the svea_sim package)")
    module, _, cls = plugins[name].partition(":")
    mod = __import__(module, fromlist=[cls])
    return getattr(mod, cls)


class ControlHost(Node):
    """The process's own node: which joint it hosts (read-only)."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", topics.NAMESPACE)
        super().__init__("control_node", **kwargs)
        self.joint = declare(self, "joint", "sim", "the joint this process drives: sim (simulated plant) or can "
                             "(the CAN hardware node); plugins of the svea_control.joints group", read_only=True)
        self.executor_kind = declare(self, "executor", "events", "executor: events or single", read_only=True)


def main(args: Sequence[str] | None = None) -> int:
    init(args)
    try:
        host = ControlHost()
        joint_cls = load_joint(host.joint)
        torque = TorqueControllerNode(parameter_overrides=DIRECT)
        impedance = ImpedanceControllerNode(parameter_overrides=DIRECT)
        joint = joint_cls(parameter_overrides=DIRECT)
        joint.attach(impedance, torque)
    except Exception as exc:  # noqa: BLE001 - a bad parameter ends the process with its reason
        print(f"error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    joint.start_direct()
    # closed in this order at shutdown: the joint first, so that its cycle thread has
    # stopped calling the controllers' stages before they are destroyed
    return spin_nodes([joint, torque, impedance, host], host.executor_kind)


if __name__ == "__main__":
    raise SystemExit(main())
