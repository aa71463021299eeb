"""``plant``: the simulated FJR plant (3)-(5) as a node, a drop-in for the hardware.

Each cycle it publishes ``joint_states`` (encoder q, exact qdot, tau_j) and
``motor_states`` (encoder theta, exact thetadot, tau_m applied), named by the system's
joints and stamped in ROS time: cycle k at the start time plus k periods
(:class:`~svea_control.runtime.CycleClock`; realtime: the start read from the node's
clock once; lockstep: 0, for the plant is the clock there and publishes its stamps on
``/clock``, which the other nodes follow with ``use_sim_time``), and applies the motor
torque command that answers it.

Modes (parameter ``mode``):

* ``lockstep``: the plant advances one period only when the command answering
  the current state has arrived, and publishes ``/clock``: deterministic,
  bit-for-bit repeatable runs through the ROS graph.  If no command comes within
  ``lockstep_timeout`` seconds (wall), the watchdog trips.
* ``realtime``: fixed rate against the wall clock (sleep, then spin for the last
  ``spin_margin_us``), applying the newest command.  A tick missed by a late wake-up
  is skipped, not caught up (the next deadline is a whole period after the late wake, so
  the answer to the next state has time to come): the cycle counter moves on by it, so the
  stamps stay the clock's, and the plant is not integrated over it (``dropped_ticks``): a
  simulated joint that cannot keep up loses that time rather than fall further behind.
  Commands are counted as on time (arrived before the next tick), late (arrived after it;
  used if still the newest and at most ``max_command_age`` cycles old) or missing.  The cycle is the
  joint host's (:class:`~svea_control.runtime.host.JointHost`), whose command source is the
  graph (:class:`~svea_control.runtime.host.AnsweredByTopic`): the state is published, and the period is integrated as soon as the command
  answering it arrives, so that at the tick the next state is only published; without
  an answer by the tick, the period is integrated then with the command rule's choice.
  Either way the same command is applied over the same period
  (``integrate_on_answer: false`` always waits for the tick).

Command rule: a command whose stamp is older than ``max_command_age`` cycles is
refused (counted as stale); a malformed command (wrong length, NaN, |tau_m| above
``tau_m_max``) is refused and counted.  Watchdog: no acceptable command for
``watchdog_cycles`` cycles -> safe torque off (tau_m = 0), latched until the
``~/enable`` service.  Before the first command ever arrives the plant holds
still with tau_m = 0 (standby), which does not trip the watchdog.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from std_srvs.srv import Trigger

from svea_control.core import make_gravity
from svea_control.core.config import load_system, load_yaml, resolve_config, system_from_dict
from svea_control.nodes.common import EXECUTOR, diagnostics_msg, main_for, print_summary, status, wall_timer
from svea_control.nodes.joint_host import (CPU_AFFINITY, MAX_COMMAND_AGE, MIN_SUBSCRIBERS, PUBLISH_RATE_HZ, QOS_RELIABLE,
                                            RT_PRIORITY, JointHostNode)
from svea_control.nodes.lifecycle import AUTOSTART, LIFECYCLE_SERVICES, SUCCESS, bring_up, lifecycle_state
from svea_control.nodes.schema import Derived, Param, Schema, Service, Topic
from svea_control.nodes.setpoint_input import SETPOINT_PARAMS, SetpointInput
from svea_control.runtime import SetpointSchedule
from svea_msgs_py import qos, topics

from ..joint import SimulatedJoint
from ..bench_model import BenchParams
from ..plant import FJRPlant, PlantParams
from ..scenario import load_scenario

MODES = ("lockstep", "realtime")


def _flatten(prefix: str, d: dict[str, Any], out: dict[str, Any]) -> None:
    for k, v in d.items():
        if isinstance(v, dict):
            _flatten(f"{prefix}{k}.", v, out)
        elif v is not None:    # null: the default (a ROS parameter has no null)
            out[f"{prefix}{k}"] = v


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in flat.items():
        cur = out
        parts = k.split(".")
        for p in parts[:-1]:
            cur = cur.setdefault(p, {})
        cur[parts[-1]] = v
    return out


def _as_param(v: Any) -> Any:
    """A YAML value of the system file -> a ROS parameter value of the same shape
    (numbers as doubles, lists as double arrays)."""
    if isinstance(v, bool) or isinstance(v, str):
        return v
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, list):
        return [float(x) for x in v]
    return v


class PlantContext:
    """The system file the plant's derived defaults come from."""

    def __init__(self, values: dict[str, Any]) -> None:
        self.v = values

    @cached_property
    def raw(self) -> dict[str, Any]:
        return load_yaml(resolve_config(self.v["system_file"], "systems"))

    @property
    def n(self) -> int:
        return int(self.raw.get("joints", 1))


SYSTEM_SECTIONS = ("actuator", "plant", "gravity", "bench")

SCHEMA = Schema(
    node=topics.PLANT, package="svea_sim", executable="plant", hosted_in="`control_node` (joint sim)",
    summary="The simulated plant (3)-(5) behind the joint interface: publishes the states each cycle and applies "
            "the newest acceptable command (watchdog, command age). Every key of the system file's actuator, "
            "plant, gravity and bench sections is also a read-only parameter (`plant.M`, `actuator.K_j`, "
            "`bench.tau_j_noise`, ...).",
    params=(
        EXECUTOR,
        AUTOSTART,
        Param("system_file", "string", "table2_svea", "system YAML (path or name under config/systems)",
              read_only=True),
        Param("mode", "string", "lockstep", "lockstep: advance when the command comes, publish /clock; "
              "realtime: paced at rate_hz", choices=MODES, read_only=True),
        Param("rate_hz", "double", 3000.0, "cycle rate", unit="Hz", lo=1.0, hi=20000.0, read_only=True),
        Param("substeps", "int", 0, "RK4 sub-steps per cycle (0: from the plant's fastest time scale)", lo=0,
              hi=1000, read_only=True),
        Param("encoder_resolution", "double", 0.0, "encoder quantisation of the published positions", unit="rad",
              lo=0.0, read_only=True),
        Param("tau_j_resolution", "double", 0.0, "quantisation of the published joint torque", unit="Nm", lo=0.0,
              read_only=True),
        Param("q0", "double[]", Derived("zeros", lambda c: [0.0] * c.n), "initial link position (at rest)",
              unit="rad", per_joint=True, read_only=True),
        Param("duration", "double", 0.0, "stop advancing after this plant time (0: run until stopped)", unit="s",
              lo=0.0, read_only=True),
        Param("scenario_file", "string", "", "optional scenario YAML: its tau_ext schedule is applied by the plant "
              "from its first cycle on", read_only=True),
        Param("watchdog_cycles", "int", 0, "cycles without an acceptable command before safe torque off (0: 100 ms "
              "worth at rate_hz)", lo=0, hi=1000000, read_only=True),
        MAX_COMMAND_AGE,
        Param("lockstep_timeout", "double", 2.0, "lockstep: wall seconds to wait for a command before the "
              "watchdog trips", unit="s", lo=0.001, hi=3600.0, read_only=True),
        Param("spin_margin_us", "double", 10.0, "realtime: busy-wait at most this long before each tick",
              unit="us", lo=0.0, hi=1e6, read_only=True),
        Param("integrate_on_answer", "bool", True, "realtime: integrate the period as soon as the command "
              "answering the newest state arrives (false: at the tick, before publishing)", read_only=True),
        RT_PRIORITY,
        CPU_AFFINITY,
        Param("trigger", "string", "topic", "topic: commands arrive on motor_torque_cmd; direct: the controllers "
              "composed in this process are called in the cycle", choices=("topic", "direct"), read_only=True),
        MIN_SUBSCRIBERS,
        PUBLISH_RATE_HZ,
        QOS_RELIABLE,
        *SETPOINT_PARAMS,
    ),
    publishes=(
        Topic(topics.JOINT_STATES, "sensor_msgs/msg/JointState", "CONTROL_PUB", "q, qdot, tau_j"),
        Topic(topics.MOTOR_STATES, "sensor_msgs/msg/JointState", "CONTROL_PUB",
              "theta, thetadot, tau_m applied over the previous period"),
        Topic(topics.CLOCK, "rosgraph_msgs/msg/Clock", "CLOCK", "plant time", "mode lockstep"),
        Topic(topics.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "DIAGNOSTICS",
              "timing (late, missing, jitter, stalls), command counters, watchdog (1 Hz)"),
    ),
    subscribes=(
        Topic(topics.MOTOR_TORQUE_CMD, "sensor_msgs/msg/JointState", "CONTROL", "effort tau_m", "trigger topic"),
        Topic(topics.TAU_EXT, "sensor_msgs/msg/JointState", "SETPOINT",
              "external torque by joint name: effort; stamp zero or not after now(): at once, a later stamp: from "
              "that time on"),
    ),
    services=(
        Service("~/enable", "std_srvs/srv/Trigger", "clear safe torque off (only while active)"),
        Service("~/disable", "std_srvs/srv/Trigger", "safe torque off"),
        *LIFECYCLE_SERVICES,
    ),
    lifecycle=(
        ("configure", "nothing to open"),
        ("activate", "start the cycle; on a later activation: clear safe torque off"),
        ("deactivate", "safe torque off, plant time runs on"),
        ("cleanup", "stop the cycle"),
    ),
)
"""The plant node's parameters, topics and services."""


class PlantNode(JointHostNode):
    """The simulated plant (see module docstring): a joint host
    (:class:`~svea_control.nodes.joint_host.JointHostNode`) whose joint is
    :class:`~svea_sim.joint.SimulatedJoint`.

    Lifecycle: *configure* has nothing to open (the plant is built from its parameters
    at construction); the first *activate* starts the cycle, a later one clears safe
    torque off; *deactivate* commands zero torque while the plant time runs on, as a real
    joint's would; *cleanup* stops the cycle.
    """

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", topics.NAMESPACE)
        super().__init__(topics.PLANT, **kwargs)
        ctx = PlantContext({})
        g = SCHEMA.declare(self, ctx, n=lambda c: c.n)
        autostart, sys_file, raw, n = bool(g["autostart"]), g["system_file"], ctx.raw, ctx.n
        flat: dict[str, Any] = {}
        for sec in SYSTEM_SECTIONS:
            _flatten(f"{sec}.", dict(raw.get(sec, {}) or {}), flat)
        vals = {}
        for k, v in flat.items():   # named by the system file: documented as a group in SCHEMA
            vals[k] = self.declare_parameter(k, _as_param(v), ParameterDescriptor(
                description=f"{k} from {sys_file} (physical plant, read-only)", read_only=True)).value
        # the robot description (joint names, and the links of link_dynamics / gravity urdf) is
        # the system file's, found beside it as load_system finds it
        sys_path = resolve_config(sys_file, "systems")
        described = {k: raw[k] for k in ("robot_description", "joint_names") if k in raw}
        system = system_from_dict({"joints": n, **described, **_nest(vals)}, sys_path.parent)
        self.actuator = system.actuator
        plant_params = PlantParams.from_system(system)
        self.plant = FJRPlant(system.actuator, plant_params, make_gravity(system.gravity),
                              BenchParams.from_dict(system.bench, n, plant_params.F_c))
        self.mode = g["mode"]
        rate_hz = float(g["rate_hz"])
        self.substeps = int(g["substeps"]) or self.plant.substeps_for(1.0 / rate_hz)
        self.watchdog_cycles = int(g["watchdog_cycles"]) or max(1, int(np.ceil(0.1 * rate_hz)))
        self._direct_trigger = g["trigger"] == "direct"
        self.init_host(load_system(resolve_config(sys_file, "systems")).joint_names, self.actuator.tau_m_max, rate_hz,
                       lockstep=self.mode == "lockstep", max_age=int(g["max_command_age"]),
                       watchdog_cycles=self.watchdog_cycles, reliable=bool(g["qos_reliable"]),
                       min_subscribers=int(g["min_subscribers"]), rt_priority=int(g["rt_priority"]),
                       cpu_affinity=g["cpu_affinity"], spin_us=float(g["spin_margin_us"]),
                       publish_rate_hz=float(g["publish_rate_hz"]), integrate_on_answer=bool(g["integrate_on_answer"]),
                       lockstep_timeout=float(g["lockstep_timeout"]), subscribe_commands=not self._direct_trigger)
        self.counts = self.gate.counts
        self.latency = self.gate.latency
        self.tau_ext = SetpointSchedule(np.zeros(n), int(g["setpoint_queue_size"]))
        if g["scenario_file"]:
            scen = load_scenario(resolve_config(g["scenario_file"], "scenarios"), n)
            for ns, val in scen.tau_ext_events():
                self.tau_ext.add_relative(ns, val)
        self.joint = SimulatedJoint(self.plant, rate_hz, np.asarray(g["q0"], dtype=float), substeps=self.substeps,
                                    encoder_resolution=float(g["encoder_resolution"]),
                                    tau_j_resolution=float(g["tau_j_resolution"]), tau_ext=self.tau_ext.at,
                                    duration_ns=int(round(float(g["duration"]) * 1e9)), clock=self.cycle_clock)
        self.gate.bind(lambda: self.joint.k)
        self.tau_ext_input = SetpointInput(self, topics.TAU_EXT, "effort", self.tau_ext, self.order, self.counts, g,
                                           limit=1e6)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_service(Trigger, topics.ENABLE, self._srv_enable)
        self.create_service(Trigger, topics.DISABLE, self._srv_disable)
        wall_timer(self, 1.0, self._publish_diagnostics)
        self.transition_error = ""
        self.gate.sto = True                # inactive until activated: zero torque
        self.get_logger().info(f"plant ready: {self.mode} at {rate_hz:g} Hz, {self.substeps} RK4 sub-steps")
        if autostart:
            bring_up(self)

    @property
    def sto(self) -> bool:
        return self.gate.sto

    @property
    def finished(self) -> bool:
        return self.joint.finished

    def stamp(self) -> int:
        return self.cycle_clock.stamp(self.joint.k)

    def t_run(self) -> float:
        """Time of the current cycle since the start [s]."""
        return self.cycle_clock.elapsed_ns(self.joint.k) * 1e-9

    # -- lifecycle -------------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.host is None:
            if self._direct_trigger and self.chain is None:
                raise RuntimeError("trigger: direct, but no controllers attached (run it in control_node)")
            self.make_host(self.joint)
            self.gate.clear_sto()
            self.start_cycle()
        else:
            self.gate.clear_sto()
        return SUCCESS

    def _torque_off(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Deactivate, shutdown and an error: zero torque, the plant time runs on."""
        self.gate.sto = True
        return SUCCESS

    on_deactivate = on_shutdown = on_error = _torque_off

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.stop_cycle()
        self.host = None
        self.gate.sto = True
        return SUCCESS

    def finished_cycle(self) -> None:
        if self.joint.finished and not self.lockstep and self.chain is None:
            self.publish_state(self.joint.read())   # realtime: the final state too (lockstep: only answered ones)
        self.get_logger().info(f"plant finished at t = {self.t_run():.3f} s after the start")

    # -- services / diagnostics ------------------------------------------------------------------------
    def _srv_enable(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if lifecycle_state(self) != "active":
            res.success, res.message = False, f"not enabled: the plant is {lifecycle_state(self)} (activate it first)"
            return res
        self.gate.clear_sto()
        res.success, res.message = True, "safe torque off cleared"
        return res

    def _srv_disable(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.gate.sto = True
        res.success, res.message = True, "safe torque off"
        return res

    def diagnostics(self) -> DiagnosticStatus:
        level, msg = DiagnosticStatus.OK, "running"
        if self.sto:
            level, msg = DiagnosticStatus.ERROR, "safe torque off"
        elif self.gate.standby:
            msg = "standby: waiting for the first command"
        elif self.finished:
            msg = "finished"
        vals = {"mode": self.mode, "lifecycle": lifecycle_state(self), "stamp_ns": self.stamp(), "t": self.t_run(),
                "rate_hz": self.rate_hz, "safe_torque_off": self.sto,
                **self.latency.percentiles_named("latency"), **self.timing_counts()}
        return status(self, level, msg, vals)

    def timing_counts(self) -> dict[str, Any]:
        """Counters plus derived late / missing numbers (:meth:`CommandGate.timing_counts`):
        a cycle's command is *on time* if it arrived before the next tick; *missing* if
        it never arrived; *late* otherwise.  Realtime also the pacer's counters, and
        ``dropped_ticks``: missed ticks, plant time lost to lateness."""
        c = super().timing_counts()
        if not self.lockstep:
            c["dropped_ticks"] = self.joint.dropped
        return c

    def _publish_diagnostics(self) -> None:
        self.pub_diag.publish(diagnostics_msg(self, [self.diagnostics()]))

    def close(self) -> None:
        """Stop the cycle thread and print the final counters (before the node is destroyed)."""
        self.stop_cycle()
        print_summary(self, {"stamp_ns": self.stamp(), "t": self.t_run(), "safe_torque_off": self.sto,
                             **self.latency.percentiles_named("latency"), **self.timing_counts()})


def main(args: Sequence[str] | None = None) -> int:
    return main_for(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
