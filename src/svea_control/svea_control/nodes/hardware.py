"""``hardware``: the elastic joint over CAN (python-can), a drop-in for the plant node;
an arm's joints on one bus, one node ID each.

Same topics, services and (where they overlap) parameters as ``svea_sim plant``:
it publishes ``joint_states`` and ``motor_states`` each cycle, named by the system's
joint and stamped in ROS time (cycle k at the start time plus k periods,
:class:`~svea_control.runtime.CycleClock`; a tick missed by a late wake-up sends no
sync and is counted, and the cycle counter moves on by it with the joint's time), and
applies the ``motor_torque_cmd`` that answers them (the plant's command rule, :class:`~svea_control.runtime.command_gate.CommandGate`).
The bus belongs to this process; the frame map is the profile file
(``config/can/*.yaml``).

Cycle (a paced thread, optionally SCHED_FIFO), through the joint interface
:class:`~svea_control.hal.can_joint.CanJoint`: send the sync (with the command rule's
choice when the last state was not answered in time), collect the state frames until
``rx_budget`` of the period has passed, check plausibility, publish; the answer goes
out as soon as it is there (clamped to the read-only ``tau_m_max``; zero unless
enabled).  The cycle is the joint host's (:class:`~svea_control.runtime.host.JointHost`);
composed with the controllers (:meth:`HardwareNode.attach`) it is read, both laws, write,
then publish.

Safety:

* enable only through ``~/enable``, which runs the profile's handshake and answers
  when it completed (or why it failed; before the cycle runs, that it has not started);
  ``~/disable`` and every fault run the disable handshake and command zero torque;
* command watchdog: no acceptable command for ``watchdog_cycles`` -> zero torque
  and disable (latched until ``~/enable``);
* plausibility: non-finite values, an encoder step above ``max_step`` rad in one
  cycle, |tau_j| above ``tau_j_limit``, a device fault indication -> fault;
* a joint that sends no complete state for ``silent_cycles`` cycles (or no
  heartbeat within the profile's timeout), or a bus-off -> fault; the node keeps
  cycling, so that when the joint answers again ``~/enable`` re-enables it.

Everything is counted on ``/diagnostics``; malformed frames are dropped, never raised.

A CiA 402 drive (a profile with a ``canopen`` section) is brought up from its EDS in the
cycle thread before the first cycle (:func:`~svea_control.hal.cia402.bring_up`: NMT, SDO
settings and checks, PDO mapping read back); a failed bring-up is a fault that names its
step, and no cycle runs (cleanup and configure retry it).  An EMCY from the drive is a
fault.  ``~/reset`` runs the profile's fault reset (CiA 402: controlword 0x80) and clears
the latched fault without enabling.

An arm (a system of N joints): every joint runs the profile at its node ID (``node_ids``;
:meth:`~svea_control.hal.profile.CanProfile.for_node`) on the one bus, through
:class:`~svea_control.hal.can_arm.CanArm`: a cycle has a state only when every joint's
arrived, a fault of one joint (named in the fault and on ``/diagnostics``) latches every
joint to zero torque, and enabling runs every joint's handshake.  CiA 402 drives: one per node.

Lifecycle: *configure* opens the bus and starts the cyclic exchange (zero torque,
disabled); *activate* runs the enable handshake and fails, with the reason, when it
does not complete; *deactivate* runs the disable handshake (zero torque); *cleanup*
stops the exchange and closes the bus.  ``~/enable`` activates an inactive node, or
re-enables an active one after a fault; ``~/disable`` deactivates.  With
``autostart`` the node only configures itself: the motor is never enabled without
a request.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any, Callable, Sequence

import can
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from std_srvs.srv import Trigger

from svea_msgs_py import qos, topics

from ..core.config import resolve_config
from ..hal.bus_load import arm_bus_load
from ..hal.bus_open import open_bus
from ..hal.arm_bus import ArmBus
from ..hal.can_arm import CanArm
from ..hal.can_joint import CanJoint
from ..hal.cia402 import BringUpReport, Cia402Error, Cia402Link, bring_up
from ..hal.joint_bus import BusState, JointBus
from ..hal.profile import check_bus, load_profile
from ..runtime import JointReading, TorqueCommand
from .common import EXECUTOR, diagnostics_msg, main_for, print_summary, status, wall_timer
from .joint_host import (CPU_AFFINITY, MAX_COMMAND_AGE, MIN_SUBSCRIBERS, PUBLISH_RATE_HZ, QOS_RELIABLE, RT_PRIORITY,
                         JointHostNode, SystemFileContext)
from .lifecycle import AUTOSTART, FAILURE, LIFECYCLE_SERVICES, SUCCESS, autostart, lifecycle_state
from .schema import Derived, Param, Schema, Service, Topic


SCHEMA = Schema(
    node=topics.HARDWARE, package="svea_control", executable="hardware", hosted_in="`control_node` (joint can)",
    summary="The elastic joint over CAN (python-can), a drop-in for the plant node: the cyclic exchange of the "
            "profile at rate_hz, the enable handshake, the command watchdog and the plausibility checks.",
    params=(
        EXECUTOR,
        AUTOSTART,
        Param("interface", "string", "socketcan", "python-can interface (socketcan; in tests virtual, unix_dgram "
              "(svea_sim's rig between processes) and udp_multicast)", read_only=True),
        Param("channel", "string", "can0", "CAN channel", read_only=True),
        Param("bitrate", "int", 1000000, "bus (CAN FD: arbitration) bitrate: set on the robot PC with `ip link set "
              "can0 up type can bitrate ...`; must equal the profile's", unit="bit/s", lo=10000, hi=1000000,
              read_only=True),
        Param("profile_file", "string", "dlr_bench", "CAN profile (path or name under config/can)", read_only=True),
        Param("profile_files", "string[]", [], "an arm of joint types: each joint's CAN profile, in the system's "
              "joint order (empty: profile_file for every joint)", read_only=True, per_joint=True, allow_empty=True),
        Param("node_ids", "int[]", [], "each joint's node ID on the bus, in the system's joint order (empty: the "
              "profile's node_id, then the IDs after it)", lo=1, hi=127, read_only=True, per_joint=True,
              allow_empty=True),
        Param("system_file", "string", "table2_svea", "system YAML: the actuator limits", read_only=True),
        Param("rate_hz", "double", 3000.0, "cycle rate (refused on SocketCAN when the profile's frames do not fit)",
              unit="Hz", lo=1.0, hi=10000.0, read_only=True),
        Param("mode", "string", "realtime", "realtime: paced at rate_hz; lockstep (tests, composed only): each "
              "cycle waits for the joint's complete state, and the plant time advances only while the joint and "
              "the hosted controllers are enabled", choices=("realtime", "lockstep"), read_only=True),
        Param("lockstep_timeout", "double", 2.0, "lockstep: wall seconds to wait for a state before the cycle "
              "counts it missing", unit="s", lo=0.001, hi=3600.0, read_only=True),
        Param("duration", "double", 0.0, "lockstep: stop advancing after this plant time (0: run until stopped)",
              unit="s", lo=0.0, read_only=True),
        Param("rx_budget", "double", 0.6, "fraction of the period to wait for the state frames", lo=0.05, hi=0.95,
              read_only=True),
        Param("watchdog_cycles", "int", 0, "cycles without an acceptable command before zero torque and disable "
              "(0: 100 ms worth)", lo=0, hi=1000000, read_only=True),
        MAX_COMMAND_AGE,
        Param("silent_cycles", "int", 0, "cycles without a complete state before the joint counts as dead (0: 20 ms "
              "worth)", lo=0, hi=1000000, read_only=True),
        Param("max_step", "double", 0.05, "largest plausible encoder step in one cycle", unit="rad", lo=1e-6,
              read_only=True),
        Param("tau_j_limit", "double", 0.0, "largest plausible |tau_j| (0: 3 tau_m_max of each joint)", unit="Nm",
              lo=0.0, read_only=True),
        RT_PRIORITY,
        CPU_AFFINITY,
        MIN_SUBSCRIBERS,
        QOS_RELIABLE,
        PUBLISH_RATE_HZ,
        Param("tau_m_max", "double[]", Derived("system_file: actuator.tau_m_max",
                                               lambda c: [float(x) for x in c.system.actuator.tau_m_max]),
              "each joint's motor torque limit: every command is clamped to it (hardware)", unit="Nm", lo=0.0,
              lo_open=True, finite=False, read_only=True, per_joint=True),
    ),
    publishes=(
        Topic(topics.JOINT_STATES, "sensor_msgs/msg/JointState", "CONTROL_PUB", "q, qdot, tau_j"),
        Topic(topics.MOTOR_STATES, "sensor_msgs/msg/JointState", "CONTROL_PUB", "theta, thetadot, tau_m applied"),
        Topic(topics.CLOCK, "rosgraph_msgs/msg/Clock", "CLOCK", "the joint's time", "mode lockstep"),
        Topic(topics.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "DIAGNOSTICS",
              "timing, bus utilisation, faults, can_* frame counters (1 Hz)"),
    ),
    subscribes=(
        Topic(topics.MOTOR_TORQUE_CMD, "sensor_msgs/msg/JointState", "CONTROL", "effort tau_m"),
    ),
    services=(
        Service("~/enable", "std_srvs/srv/Trigger", "run the enable handshake (activate), or re-enable after a "
                "fault; answers with the handshake's result"),
        Service("~/disable", "std_srvs/srv/Trigger", "disable handshake, zero torque (deactivate)"),
        Service("~/reset", "std_srvs/srv/Trigger", "clear a latched fault with the profile's reset sequence (CiA "
                "402: fault reset), staying disabled"),
        *LIFECYCLE_SERVICES,
    ),
    lifecycle=(
        ("configure", "open the bus, start the cyclic exchange (zero torque, disabled)"),
        ("activate", "run the enable handshake; fails with its reason"),
        ("deactivate", "disable handshake, zero torque"),
        ("cleanup", "stop the exchange, close the bus"),
    ),
)
"""The hardware node's parameters, topics and services."""


class HardwareNode(JointHostNode):
    """The joint on a CAN bus (see the module docstring): a joint host
    (:class:`~svea_control.nodes.joint_host.JointHostNode`) whose joint is
    :class:`~svea_control.hal.can_joint.CanJoint`, while configured."""

    AUTOSTART = "configure"   # autostart never runs the enable handshake

    def __init__(self, bus_factory: Callable[[str, str, int], can.BusABC] | None = None, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", topics.NAMESPACE)
        super().__init__(topics.HARDWARE, **kwargs)
        ctx = SystemFileContext({})
        g = SCHEMA.declare(self, ctx)
        do_autostart = bool(g["autostart"])
        self.transition_error = ""
        system = ctx.system
        self.actuator = system.actuator
        if not all(math.isfinite(float(x)) for x in self.actuator.tau_m_max):
            raise ValueError(f"system_file {g['system_file']}: actuator.tau_m_max must be finite on hardware "
                             "(the motor torque limit the node clamps to)")
        names = list(g["profile_files"]) or [g["profile_file"]] * system.n
        if len(names) != system.n:
            raise ValueError(f"profile_files: {len(names)} profiles for the {system.n} joints of {g['system_file']}")
        loaded = {n: load_profile(resolve_config(n, "can")) for n in dict.fromkeys(names)}
        base = loaded[names[0]]
        ids = [int(x) for x in g["node_ids"]] or [base.node_id + i for i in range(system.n)]
        if len(ids) != system.n:
            raise ValueError(f"node_ids: {len(ids)} IDs for the {system.n} joints of {g['system_file']} "
                             f"({', '.join(system.joint_names)})")
        if len(set(ids)) != len(ids):
            raise ValueError(f"node_ids: each joint needs its own node ID, got {ids}")
        if system.n > 1 and any(p.canopen is not None for p in loaded.values()):
            raise ValueError(f"profile {base.name}: several CiA 402 drives on one bus are not supported (one drive "
                             "per hardware node)")
        #: each joint's profile at its node ID (an arm: on one bus, checked for colliding frames)
        self.profiles = tuple(loaded[n].for_node(i) for n, i in zip(names, ids))
        if system.n > 1:
            check_bus(self.profiles, system.joint_names)
        self.node_ids = tuple(ids)
        self.profile = self.profiles[0]
        if any(int(g["bitrate"]) != p.bitrate for p in self.profiles):
            raise ValueError(f"bitrate {g['bitrate']} differs from the profile's {self.profile.bitrate} "
                             f"({self.profile.name})")
        rate_hz = float(g["rate_hz"])
        lockstep = g["mode"] == "lockstep"
        if lockstep and (self.profile.sync_frame is None or self.profile.command_is_sync):
            raise ValueError(f"mode lockstep needs a profile with a sync frame of its own ({self.profile.name} "
                             f"has {'its command as the sync' if self.profile.command_is_sync else 'none'}): a "
                             "lockstep idle cycle syncs without commanding")
        self.lockstep_timeout = float(g["lockstep_timeout"])
        self.duration_ns = int(round(float(g["duration"]) * 1e9))
        self.rx_budget = float(g["rx_budget"])
        self.bus_load = arm_bus_load(self.profiles)
        why = self.bus_load.check(rate_hz, self.rx_budget)
        real_bus = bus_factory is None and g["interface"] == "socketcan"
        if why and real_bus:
            raise ValueError(f"{why}: lower rate_hz, or use a profile with fewer or shorter frames")
        if why:   # virtual and UDP buses have no bit timing: the cycle runs, a real bus could not carry it
            self.get_logger().warning(f"{why} (this bus has no bit timing, so it runs here)")
        self.max_step = float(g["max_step"])
        self.tau_j_limit = float(g["tau_j_limit"])   # 0: 3 tau_m_max of each joint
        wd = int(g["watchdog_cycles"]) or max(1, int(math.ceil(0.1 * rate_hz)))
        self.init_host(system.joint_names, self.actuator.tau_m_max, rate_hz, lockstep=lockstep,
                       max_age=int(g["max_command_age"]), watchdog_cycles=wd, reliable=bool(g["qos_reliable"]),
                       min_subscribers=int(g["min_subscribers"]), rt_priority=int(g["rt_priority"]),
                       cpu_affinity=g["cpu_affinity"], lockstep_timeout=self.lockstep_timeout,
                       publish_rate_hz=float(g["publish_rate_hz"]))
        self._factory = bus_factory or (lambda iface, ch, br: open_bus(iface, ch, self.profile))
        self._bus_args = (g["interface"], g["channel"], int(g["bitrate"]))
        self._silent = int(g["silent_cycles"]) or max(2, int(math.ceil(0.02 * rate_hz)))
        self.bus: can.BusABC | None = None
        self.jb: JointBus | None = None     # the first joint's exchange (an arm's bus state is every joint's)
        self.joint: CanJoint | CanArm | None = None   # the joint interface of the cycle, while configured
        self.arm_bus: ArmBus | None = None
        self.cia402: Cia402Link | None = None
        self.cia402_report: BringUpReport | None = None
        self.bringup_error = ""
        self.counts = {"published": 0}
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_service(Trigger, topics.ENABLE, self._srv_enable)
        self.create_service(Trigger, topics.DISABLE, self._srv_disable)
        self.create_service(Trigger, topics.RESET, self._srv_reset)
        wall_timer(self, 1.0, self._publish_diagnostics)
        self._lock = threading.Lock()        # the cycle, and the joint's transitions from the services
        if do_autostart:
            autostart(self)

    # -- lifecycle ------------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        iface, ch, br = self._bus_args
        self.cia402, self.cia402_report, self.bringup_error = None, None, ""
        try:
            self.bus = self._factory(iface, ch, br)
        except (can.CanError, OSError, ValueError) as exc:
            self.transition_error = f"cannot open CAN {iface}:{ch}: {exc}"
            self.get_logger().error(self.transition_error)
            return FAILURE
        a = self.actuator
        lockstep_timeout = self.lockstep_timeout if self.lockstep else None
        if len(self.profiles) > 1:
            names = tuple(self.names)
            self.arm_bus = ArmBus(self.bus, self.profiles, names)
            j = CanArm(self.arm_bus, names, self.rate_hz, a.tau_m_max, a.K_j, silent_cycles=self._silent,
                       stamps=self.cycle_clock, rx_budget=self.rx_budget, max_step=self.max_step,
                       tau_j_limit=self.tau_j_limit or None, lockstep_timeout=lockstep_timeout)
            self.jb = j.buses[0]
        else:
            self.jb = JointBus(self.bus, self.profile, silent_cycles=self._silent)
            j = CanJoint(self.jb, self.rate_hz, float(a.tau_m_max[0]), float(a.K_j[0]), rx_budget=self.rx_budget,
                         max_step=self.max_step, tau_j_limit=self.tau_j_limit or None,
                         lockstep_timeout=lockstep_timeout, stamps=self.cycle_clock)
        j.k = self.gate.k                    # the cycle counter goes on across a reconfigure
        j.sto_source = lambda: self.gate.sto
        j.on_fault = self._on_fault
        j.on_enabled = self.gate.clear_sto
        self.joint = j
        self.make_host(j, deferred=self.chain is None, ready=self._ready if self.lockstep else None, idle=j.poll,
                       lock=self._lock)
        self.start_cycle()
        joints = "" if len(self.profiles) == 1 else f" ({len(self.profiles)} joints at nodes " \
            f"{', '.join(map(str, self.node_ids))})"
        self.get_logger().info(f"hardware configured: {self.profile.name}{joints} on {self.bus.channel_info} at "
                               f"{self.rate_hz:g} Hz (disabled: activate, or call ~/enable)")
        return SUCCESS

    def before_cycle(self) -> bool:
        """A CiA 402 drive's bring-up, in the cycle thread before the first cycle."""
        if self.profile.canopen is None or self.jb is None:
            return True
        self.bringup_error = ""
        try:
            link, report = bring_up(self.bus, self.profile, self.rate_hz, float(self.actuator.tau_m_max[0]))
        except (Cia402Error, can.CanError) as exc:
            self.bringup_error = str(exc)
            self.joint.set_fault(f"CiA 402 bring-up: {exc}")
            return False
        joint = self.joint
        self.jb.last_heartbeat = self.jb.clock()   # the heartbeats during the bring-up went to canopen
        link.on_emcy = lambda code, text: joint.set_fault(f"EMCY 0x{code:04X} from the drive: {text}")
        self.jb.on_other = link.dispatch
        self.cia402, self.cia402_report = link, report
        self.get_logger().info(report.summary())
        return True

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        ok, msg = self._enable()
        if not ok:
            self.transition_error = msg
            self.get_logger().error(msg)
            return FAILURE
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._disable_now()
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._shut_bus()
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._shut_bus()
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.joint is not None:
            with self._lock:
                self.joint.enabled = False
        self._shut_bus()
        return SUCCESS

    def _shut_bus(self) -> None:
        """Zero torque and disable on the bus, stop the cycle, close the bus."""
        self.stop_cycle()
        if self.bus is None:
            return
        try:
            self.joint.stop()
        except can.CanError:
            pass
        (self.arm_bus or self.bus).shutdown()
        self.bus = self.arm_bus = None

    @property
    def enabled(self) -> bool:
        return self.joint is not None and self.joint.enabled

    @property
    def fault(self) -> str:
        return "" if self.joint is None else self.joint.fault

    # -- the cycle ------------------------------------------------------------------------------
    def deliver(self, cmd: TorqueCommand) -> None:
        """The answer to the newest state goes out at once."""
        if self.joint is not None:
            if self.arm_bus is None:
                self.joint.answer(cmd.stamp_ns, float(cmd.tau_m[0]))
            else:
                self.joint.answer(cmd.stamp_ns, cmd.tau_m)

    def cycle_failed(self, exc: Exception) -> None:
        """An error ended the cycle: latch it as the fault, then zero torque and the disable
        fields on the bus, so that the joint does not hold the last command."""
        if self.joint is None:
            return
        try:
            with self._lock:
                self.joint.set_fault(f"cycle stopped: {exc!r}")
                self.joint.stop()
        except Exception as again:  # noqa: BLE001 - the bus may be what failed
            self.get_logger().error(f"could not command zero torque after the cycle stopped: {again!r}")

    def on_trip(self, reason: str) -> None:
        if self.joint is not None:   # the fault logs it
            self.joint.set_fault(f"watchdog: {reason}")

    def _on_fault(self, reason: str) -> None:
        self.get_logger().error(f"fault: {reason}: zero torque, disabled (call ~/enable to resume)")

    def publish_state(self, r: JointReading) -> None:
        super().publish_state(r)
        self.counts["published"] += 1

    def _ready(self) -> bool:
        """Lockstep: the plant time advances only while the joint and the hosted
        controllers are enabled (and before ``duration``)."""
        if not self.enabled or self.fault or self.gate.sto:
            return False
        if self.duration_ns and self.cycle_clock.elapsed_ns(self.gate.k) >= self.duration_ns:
            return False
        return self.controllers_enabled()

    # -- services -------------------------------------------------------------------------------
    def _run_handshake(self, what: str, timeout: float) -> tuple[bool, str]:
        with self._lock:
            self.joint.start_handshake(what)
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            r = self.joint.handshake_result
            if r is not None and r[0] == what:
                return r[1], r[2]
            time.sleep(0.005)
        return False, f"{what}: no answer within {timeout:g} s"

    def _enable(self) -> tuple[bool, str]:
        """Run the enable handshake: (success, what happened)."""
        if self.jb is None:
            return False, "not enabled: the node is not configured (the bus is closed)"
        if self.bringup_error:
            return False, f"not enabled: CiA 402 bring-up failed: {self.bringup_error}"
        if not self.cycling.is_set() and self.profile.canopen is not None and self.cia402 is None:
            return False, "not enabled: the drive is being brought up (CiA 402), try again"
        if not self.cycling.is_set():  # the handshake's answers arrive only with the cyclic exchange
            return False, (f"not enabled: the cycle has not started (it waits for {self.min_subscribers} "
                           f"subscribers of joint_states, {self.pub_link.get_subscription_count()} so far)")
        timeout = sum(s.timeout_ms for s in self.profile.handshake["enable"]) * 1e-3 + 0.5
        ok, msg = self._run_handshake("enable", timeout)
        return ok, ("enabled after the handshake" if ok else f"not enabled: {msg}")

    def _disable_now(self) -> str:
        if self.joint is None:
            return "disabled: zero motor torque (the bus is closed)"
        timeout = sum(s.timeout_ms for s in self.profile.handshake.get("disable", ())) * 1e-3 + 0.5
        ok, msg = self._run_handshake("disable", timeout)
        return "disabled: zero motor torque" + ("" if ok else f" ({msg})")

    def _srv_enable(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        state = lifecycle_state(self)
        if state == "inactive":          # ~/enable is the activate transition here
            self.transition_error = ""
            ok = self.trigger_activate() == SUCCESS
            res.success, res.message = ok, ("enabled after the handshake" if ok else
                                            self.transition_error or "activation failed")
            return res
        if state != "active":
            res.success, res.message = False, f"not enabled: the node is {state} (configure it first)"
            return res
        res.success, res.message = self._enable()   # active: re-enable after a fault
        return res

    def _srv_reset(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if self.joint is None or not self.cycling.is_set():
            res.success, res.message = False, ("not reset: " + (f"CiA 402 bring-up failed: {self.bringup_error}"
                                                                if self.bringup_error else "the cycle is not running"))
            return res
        # without a reset sequence of the profile's: the latch cleared, if the device indicates no fault
        steps = self.profile.handshake.get("reset", ())
        ok, msg = self._run_handshake("reset", sum(s.timeout_ms for s in steps) * 1e-3 + 0.5)
        res.success = ok
        res.message = f"{'reset' if ok else 'not reset'}: {msg}; disabled (call ~/enable)"
        return res

    def _srv_disable(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if lifecycle_state(self) == "active":
            self.trigger_deactivate()
            res.success, res.message = True, "disabled: zero motor torque (deactivated)"
            return res
        res.success, res.message = True, self._disable_now()
        return res

    # -- diagnostics --------------------------------------------------------------------------------
    def diagnostics(self) -> DiagnosticStatus:
        # the counters first: a trip counted there has already disabled the joint (CommandGate.trip)
        timing = self.timing_counts()
        level, msg = DiagnosticStatus.OK, "enabled" if self.enabled else "disabled (zero torque)"
        if self.joint is None or not self.joint.seen:
            level, msg = DiagnosticStatus.WARN, "waiting for the joint to answer"
        if self.fault:
            level, msg = DiagnosticStatus.ERROR, f"fault: {self.fault}"
        elif self.jb is None:
            level, msg = DiagnosticStatus.WARN, f"{lifecycle_state(self)}: the bus is closed"
        elif self.jb.bus_state != BusState.ACTIVE:
            level, msg = DiagnosticStatus.WARN, f"bus {self.jb.bus_state}"
        bus_state = str(self.jb.bus_state) if self.jb is not None else "closed"
        vals = {"profile": self.profile.name, "lifecycle": lifecycle_state(self), "stamp_ns": self.gate.stamp(),
                "t": self.cycle_clock.elapsed_ns(self.gate.k) * 1e-9,
                "rate_hz": self.rate_hz, "bus_utilization": round(self.bus_load.utilization(self.rate_hz), 3), "enabled": self.enabled, "fault": self.fault, "bus_state": bus_state,
                "safe_torque_off": self.gate.sto or not self.enabled,
                **({"cia402": self.bringup_error or (self.cia402_report.summary() if self.cia402_report else
                                                     "bringing up"),
                    "emcy": self.cia402.emcy_count if self.cia402 else 0} if self.profile.canopen else {}),
                **self.gate.latency.percentiles_named("latency"), **timing, **self.counts,
                **self._can_counts()}
        return status(self, level, msg, vals)

    def _can_counts(self) -> dict[str, Any]:
        if self.jb is None:
            return {}
        if isinstance(self.joint, CanArm):
            return {**self.joint.joint_counts(), "can_shared_frames_tx": self.joint.arm_bus.frames_tx}
        return {**self.joint.counts, **{f"can_{k}": v for k, v in self.jb.counts.as_dict().items()}}

    def _publish_diagnostics(self) -> None:
        self.pub_diag.publish(diagnostics_msg(self, [self.diagnostics()]))

    def close(self) -> None:
        """Zero torque, disable, stop the cycle, close the bus, print the counters."""
        counts = self._can_counts()
        self._shut_bus()
        print_summary(self, {"stamp_ns": self.gate.stamp(), "t": self.cycle_clock.elapsed_ns(self.gate.k) * 1e-9,
                             "fault": self.fault,
                             **self.gate.latency.percentiles_named("latency"), **self.timing_counts(),
                             **self.counts, **counts})


def main(args: Sequence[str] | None = None) -> int:
    return main_for(HardwareNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
