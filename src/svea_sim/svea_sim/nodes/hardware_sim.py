"""``hardware_sim``: the hardware node and a virtual joint in one process, on
python-can's ``virtual`` bus (which does not cross processes): the real HAL code
path -- profile, codec, cyclic exchange, handshake, safety -- against the
simulated plant.  The ``virtual_joint`` node owns the device side; it takes the
scenario's timed ``tau_ext`` like the plant node does.

``hardware_sim --composed --ros-args ...`` also hosts both controllers and runs them
in the hardware node's cycle, as ``control_node`` with ``joint: can`` does on the
robot; ``--split`` the torque loop only (tau_d by topic from the impedance process).
``--device-in-thread`` makes the joint answer inside the hardware node's send()
(:class:`~svea_sim.device_bus.DeviceBus`): a joint that answers at once."""

from __future__ import annotations

import os
import sys
from typing import Any, Sequence

import can
import numpy as np
import rclpy
from rclpy.node import Node

from svea_control.core.config import load_system, resolve_config
from svea_control.core.scenario import load_scenario
from svea_control.nodes.common import init, spin_nodes
from svea_control.nodes.schema import Param, Schema, Topic
from svea_control.deployment import Deployment
from svea_control.nodes.control_node import host_stack
from svea_control.nodes.hardware import HardwareNode
from svea_control.nodes.setpoint_input import SETPOINT_PARAMS, SetpointInput
from svea_control.rt import RealtimeError, apply_realtime
from svea_control.runtime import SetpointSchedule
from svea_msgs_py import topics

from ..device_bus import DeviceBus
from ..bench_model import BenchParams
from ..plant import PlantParams
from ..virtual_device import make_virtual_joint
from ..virtual_arm import VirtualArm
from ..virtual_joint import FaultInjection


ERROR_FRAMES = ("", "bus_off", "error_passive", "restarted")

SCHEMA = Schema(
    node="virtual_joint", package="svea_sim", executable="hardware_sim",
    summary="The device side of a CAN profile, backed by the plant, in the hardware_sim process: it answers the "
            "hardware node's frames as the joint module would, with fault injection settable at runtime.",
    params=(
        Param("q0", "double[]", [], "initial link position of each joint, at rest (empty: 0)", unit="rad",
              read_only=True, allow_empty=True),
        Param("encoder_resolution", "double", 0.0, "encoder quantisation (before the frame's own)", unit="rad",
              lo=0.0, read_only=True),
        Param("scenario_file", "string", "", "optional scenario YAML: its tau_ext schedule (as the plant node "
              "applies it, from the first cycle on)", read_only=True),
        Param("fault_joints", "string[]", [], "an arm: the joints the fault injection applies to (empty: every "
              "joint)", read_only=True, allow_empty=True),
        Param("silent", "bool", False, "fault injection: stop answering"),
        Param("fault", "bool", False, "fault injection: raise the device fault"),
        Param("drop_rate", "double", 0.0, "fault injection: fraction of state frames dropped", lo=0.0, hi=1.0),
        Param("wrong_dlc_rate", "double", 0.0, "fault injection: fraction of state frames sent one byte short",
              lo=0.0, hi=1.0),
        Param("unknown_id_rate", "double", 0.0, "fault injection: per cycle, chance of a frame with an unknown ID",
              lo=0.0, hi=1.0),
        Param("error_frame", "string", "", "fault injection: send this error frame once", choices=ERROR_FRAMES),
        Param("heartbeat_loss", "bool", False, "fault injection: stop the heartbeat, keep answering"),
        Param("overcurrent", "bool", False, "fault injection (CiA 402 profiles): EMCY 0x2310 and FAULT"),
        Param("rt_priority", "int", 0, "SCHED_FIFO priority of the joint's thread (0: default)", lo=0, hi=99,
              read_only=True),
        *SETPOINT_PARAMS,
    ),
    subscribes=(Topic(topics.TAU_EXT, "sensor_msgs/msg/JointState", "SETPOINT", "timed external torque"),),
)
"""The virtual joint node's parameters."""


class VirtualJointNode(Node):
    """The device side (see the module docstring)."""

    def __init__(self, channel: str, hardware: HardwareNode, device_bus: DeviceBus | None = None,
                 **kwargs: Any) -> None:
        kwargs.setdefault("namespace", topics.NAMESPACE)
        super().__init__("virtual_joint", **kwargs)
        v = SCHEMA.declare(self)
        res, scen_file = v["encoder_resolution"], v["scenario_file"]
        sys_file = hardware.get_parameter("system_file").value
        system = load_system(resolve_config(sys_file, "systems"))
        q0 = [float(x) for x in v["q0"]] or [0.0] * system.n
        if len(q0) != system.n:
            raise ValueError(f"q0: {len(q0)} values for the {system.n} joints of {sys_file}")
        self.rate_hz = hardware.rate_hz
        # device_bus: the joint answers inside the host's send() (no thread of its own)
        self.device_bus = device_bus
        self.bus = device_bus.device_port if device_bus is not None else can.Bus(interface="virtual", channel=channel)
        # lockstep with the hardware node: a period is integrated when its command arrives
        self.n = system.n
        if self.n == 1:
            plant = PlantParams.from_dict(system.plant, 1)
            self.joint = make_virtual_joint(self.bus, hardware.profile, system.actuator, plant, self.rate_hz,
                                            q0=q0[0], faults=FaultInjection(), encoder_resolution=float(res),
                                            lockstep=hardware.lockstep,
                                            bench=BenchParams.from_dict(system.bench, 1, plant.F_c))
        else:   # an arm: every joint at its node, one plant (the description's links where it has them)
            self.joint = VirtualArm(self.bus, hardware.profiles, system.joint_names, system.actuator,
                                    PlantParams.from_system(system), self.rate_hz, q0=q0,
                                    faults=FaultInjection(), fault_joints=list(v["fault_joints"]) or None,
                                    encoder_resolution=float(res), lockstep=hardware.lockstep)
        # fault injection, settable at runtime (ros2 param set /svea/virtual_joint silent true)
        for name in SCHEMA.names:
            if hasattr(self.joint.faults, name):
                setattr(self.joint.faults, name, v[name])
        self.add_on_set_parameters_callback(self._on_params)
        # tau_ext at the host's stamp of each period the joint integrates (the same cycle in lockstep)
        self.stamps = hardware.cycle_clock
        self.tau_ext = SetpointSchedule(np.zeros(self.n), int(v["setpoint_queue_size"]))
        if scen_file:
            scen = load_scenario(resolve_config(scen_file, "scenarios"), self.n)
            for ns, val in scen.tau_ext_events():
                self.tau_ext.add_relative(ns, val)
        self.joint.tau_ext_at = self._tau_ext_at
        self.counts: dict[str, int] = {}
        self.tau_ext_input = SetpointInput(self, topics.TAU_EXT, "effort", self.tau_ext, hardware.order,
                                           self.counts, v, limit=1e6)
        prio = int(v["rt_priority"])
        if device_bus is None:
            self.joint.start(lambda: self._realtime(prio))
        else:
            device_bus.device = self._handle

    def _handle(self, msg: can.Message) -> None:
        self.joint.handle(msg)
        self.joint.heartbeat()

    def _realtime(self, prio: int) -> None:
        if prio > 0:
            try:
                self.get_logger().info(f"joint thread: {apply_realtime(prio)}")
            except RealtimeError as exc:
                self.get_logger().error(f"joint thread keeps default scheduling: {exc}")

    def _on_params(self, params):
        from rcl_interfaces.msg import SetParametersResult
        f = self.joint.faults
        why = SCHEMA.check(params)
        if why is not None:
            return SetParametersResult(successful=False, reason=why)
        with self.joint.lock:
            for p in params:
                if hasattr(f, p.name):
                    setattr(f, p.name, p.value)
                    if p.name == "fault" and not p.value:
                        self.joint.clear_fault()
        return SetParametersResult(successful=True)

    def _tau_ext_at(self, k: int) -> float | np.ndarray:
        v = self.tau_ext.at(self.stamps.stamp(k))
        return float(v[0]) if self.n == 1 else np.array(v, dtype=float)

    def close(self) -> None:
        if self.device_bus is None:
            self.joint.stop()
        self.bus.shutdown()


def main(args: Sequence[str] | None = None) -> int:
    init(args)
    # three busy threads share the GIL (cycle, virtual joint, executor): switch often
    sys.setswitchinterval(1e-4)
    channel = f"svea-virtual-joint-{os.getpid()}"
    argv = list(sys.argv if args is None else args)
    own = argv[: argv.index("--ros-args") if "--ros-args" in argv else len(argv)]
    deployment = "composed" if "--composed" in own else "split" if "--split" in own else "separate"
    device_bus = DeviceBus(channel) if "--device-in-thread" in own else None
    try:
        if device_bus is not None:
            factory = lambda iface, ch, br: device_bus  # noqa: E731
        else:
            factory = lambda iface, ch, br: can.Bus(interface="virtual", channel=channel)  # noqa: E731
        # composed and split as control_node hosts them: this process drives the hosted nodes' lifecycle
        hw, controllers = host_stack(Deployment(deployment, "can"),
                                     lambda o: HardwareNode(bus_factory=factory, parameter_overrides=o),
                                     record="--record" in own)
        vj = VirtualJointNode(channel, hw, device_bus)
    except Exception as exc:  # noqa: BLE001 - a bad parameter ends the process with its reason
        print(f"error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    return spin_nodes([hw, vj, *controllers], hw.get_parameter("executor").value)


if __name__ == "__main__":
    raise SystemExit(main())
