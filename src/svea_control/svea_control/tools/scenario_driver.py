"""``scenario_driver``: plays a scenario YAML into a running graph.

It publishes the scenario's q_d steps (topic ``q_d``, to the impedance node) and
external-torque pulses (topic ``tau_ext``, to the simulated plant) as timed
set-points, reliable and transient-local, so nothing of the schedule is lost and
every node applies each event on the cycle whose stamp reaches it.  With
``offset: auto`` the schedule starts ``lead`` seconds after the plant time at which
the driver first sees the loop closed (states and commands flowing); it exits
after the scenario's duration has passed in plant time.

    scenario_driver --scenario main          (any node graph on this ROS domain)
"""

from __future__ import annotations

import sys
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from svea_msgs_py import qos, topics
from svea_msgs_py.convert import TimedSetpoint, plant_time_ns, stamp_to_ns

from ..argtypes import finite, int_in, parse_args, parser
from ..core.config import resolve_config
from ..core.scenario import Scenario, load_scenario
from ..nodes.common import init, spin_nodes
from ..nodes.schema import Param, Schema, Topic


SCHEMA = Schema(
    node=topics.SCENARIO_DRIVER, package="svea_control", executable="scenario_driver",
    summary="Plays a scenario: publishes its q_d and tau_ext set-points, stamped in plant time, once the loop "
            "is closed (or at a fixed offset).",
    params=(
        Param("scenario_file", "string", "main", "scenario YAML (path or name under config/scenarios)",
              read_only=True),
        Param("joints", "int", 1, "number of joints", lo=1, hi=64, read_only=True),
        Param("offset", "double", -1.0, "plant time at which the scenario starts (< 0: auto, after the loop closes)",
              unit="s", read_only=True),
        Param("lead", "double", 0.5, "auto offset: time between seeing the loop closed and the start", unit="s",
              lo=0.0, read_only=True),
    ),
    publishes=(
        Topic(topics.Q_D, "sensor_msgs/msg/JointState", "SETPOINT", "timed q_d set-points"),
        Topic(topics.TAU_EXT, "sensor_msgs/msg/JointState", "SETPOINT", "timed external torques"),
    ),
    subscribes=(
        Topic(topics.JOINT_STATES, "sensor_msgs/msg/JointState", "CONTROL", "the plant time"),
        Topic(topics.MOTOR_TORQUE_CMD, "sensor_msgs/msg/JointState", "CONTROL", "that the loop is closed"),
        Topic(topics.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "DIAGNOSTICS", "the joint's state"),
    ),
)
"""The scenario driver's parameters and topics."""


class ScenarioDriver(Node):
    """Publishes a scenario's set-points shifted to the plant's time base."""

    def __init__(self, scenario: Scenario | None = None, *, armed: bool = True, **kwargs: Any) -> None:
        """:param armed: with the auto offset, schedule once the loop closes; ``False`` waits
            for :meth:`arm` as well (a bring-up that first enables the hardware)."""
        kwargs.setdefault("namespace", topics.NAMESPACE)
        super().__init__(topics.SCENARIO_DRIVER, **kwargs)
        v = SCHEMA.declare(self)
        f, n = v["scenario_file"], int(v["joints"])
        self.scenario = scenario or load_scenario(resolve_config(f, "scenarios"), n)
        self.n = self.scenario.q0.size
        self.names = topics.joint_names(self.n)
        off = float(v["offset"])
        self.t0_ns: int | None = None if off < 0 else int(round(off * 1e9))
        self.lead_ns = int(round(float(v["lead"]) * 1e9))
        self.pub_qd = self.create_publisher(JointState, topics.Q_D, qos.SETPOINT)
        self.pub_ext = self.create_publisher(JointState, topics.TAU_EXT, qos.SETPOINT)
        q = qos.control(True)
        self._subs = [self.create_subscription(JointState, topics.JOINT_STATES, self._on_state, q),
                      self.create_subscription(JointState, topics.MOTOR_TORQUE_CMD, self._on_cmd, q)]
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, qos.DIAGNOSTICS)
        self.plant_ns = -1
        self.saw_command = False
        self.armed = armed
        self.published = False
        if self.t0_ns is not None:
            self._publish_schedule()

    @property
    def end_ns(self) -> int | None:
        return None if self.t0_ns is None else self.t0_ns + int(round(self.scenario.duration * 1e9))

    @property
    def done(self) -> bool:
        return self.published and self.end_ns is not None and self.plant_ns >= self.end_ns

    def _on_state(self, msg: JointState) -> None:
        self.plant_ns = max(self.plant_ns, stamp_to_ns(msg.header.stamp))
        if self.t0_ns is None and self.saw_command and self.armed:
            self.t0_ns = self.plant_ns + self.lead_ns
            self._publish_schedule()

    def arm(self) -> None:
        """Let the auto offset schedule the scenario: ``lead`` after the next state."""
        self.armed = True

    def _on_cmd(self, msg: JointState) -> None:
        self.saw_command = True

    def _on_diag(self, msg: DiagnosticArray) -> None:
        """Plant time once the cycle-rate subscriptions are gone (1 Hz is enough to stop)."""
        t = plant_time_ns(msg)
        if t is not None:
            self.plant_ns = max(self.plant_ns, t)

    def _publish_schedule(self) -> None:
        t0 = self.t0_ns or 0
        for ns, val in self.scenario.q_d_events():
            self.pub_qd.publish(TimedSetpoint(t0 + ns, val).to_msg(self.names, "position"))
        for ns, val in self.scenario.tau_ext_events():
            self.pub_ext.publish(TimedSetpoint(t0 + ns, val).to_msg(self.names, "effort"))
        self.published = True
        for sub in self._subs:  # no cycle-rate load from here on
            self.destroy_subscription(sub)
        self._subs = []
        self.get_logger().info(f"scenario '{self.scenario.name}' scheduled from plant time {t0 * 1e-9:.3f} s "
                               f"for {self.scenario.duration:g} s")


def main(args: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    if "--ros-args" not in argv:
        p = parser("scenario_driver", __doc__.split("\n\n")[0],
                   examples=("scenario_driver --scenario main",
                             "scenario_driver --ros-args -p scenario_file:=main -r __ns:=/svea"),
                   exit_codes="0 the scenario was played (or SIGINT/SIGTERM); 2 bad input")
        p.add_argument("--scenario", default="main", help="scenario YAML (path or name under config/scenarios)")
        p.add_argument("--joints", type=int_in(1, 64), default=1, help="number of joints")
        p.add_argument("--offset", type=finite, default=-1.0,
                       help="plant time [s] at which the scenario starts (< 0: after the loop closes)")
        p.add_argument("--lead", type=finite, default=0.5, help="auto offset: seconds between the closed loop and "
                       "the start")
        a = parse_args(p, argv[1:])
        argv = [argv[0], "--ros-args", "-p", f"scenario_file:={a.scenario}", "-p", f"joints:={a.joints}",
                "-p", f"offset:={a.offset}", "-p", f"lead:={a.lead}"]
    init(argv)
    node = ScenarioDriver()
    return spin_nodes([node], "events", until=lambda: node.done)


if __name__ == "__main__":
    raise SystemExit(main())
