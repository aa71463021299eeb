"""The joint-host node: the ROS shell of a :class:`~svea_control.runtime.host.JointHost`.

The plant node (``svea_sim``) and the hardware node are joint hosts: this base holds
what both do around the cycle, and each adds only what is its own (the simulated joint
and its parameters; the bus lifecycle, the enable handshake and the CAN counters):

* the cycle thread (rt priority and CPUs applied, the wait for ``min_subscribers``
  readers of ``joint_states``, the stamps' start time read once);
* ``joint_states``, ``motor_states`` and, in lockstep, ``/clock`` (the joint's time);
* the ``motor_torque_cmd`` subscription, each command checked by the command rule;
* :meth:`JointHostNode.attach`, typed by :class:`TorquePort` and :class:`ImpedancePort`:
  the controller nodes' stages run in this cycle and their outputs are published
  through their own publishers;
* the pacer's counters on ``/diagnostics`` and the summary at shutdown.
"""

from __future__ import annotations

import math
import threading
import time
from functools import cached_property
from typing import Any, Protocol, Sequence

import numpy as np
import rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from svea_msgs_py import qos, topics
from svea_msgs_py.convert import JointOrder, JointStateWriter, MessageError, ns_to_stamp, read_torque_command

from ..core.config import SystemConfig, load_system, resolve_config
from ..core.params import SignalChainParams
from ..rt import RealtimeError
from ..runtime import (CommandGate, CommandRefused, ControllerChain, CycleClock, CycleResult, ExternalTauD,
                       ImpedanceStage, JointReading, Pacer, TorqueCommand, TorqueStage)
from ..runtime.host import AnsweredByTopic, HostedJoint, JointHost, Lockstep, Paced
from .lifecycle import ManagedNode
from .schema import Param


class TorquePort(Protocol):
    """What a joint host takes from the torque controller node it runs in its cycle."""

    enabled: bool
    stage: TorqueStage
    signal: SignalChainParams
    tau_d_ext: ExternalTauD

    def publish_command(self, stamp_ns: int, tau_m: np.ndarray, t0_ns: int, compute_ns: int | None = None) -> Any:
        ...


class ImpedancePort(Protocol):
    """What a joint host takes from the impedance controller node it runs in its cycle."""

    enabled: bool
    stage: ImpedanceStage
    signal: SignalChainParams

    def q_d_at(self, stamp_ns: int) -> np.ndarray:
        ...

    def publish_output(self, stamp_ns: int, q_d: np.ndarray, tau_d: np.ndarray, tau_d_dot: np.ndarray,
                       t0_ns: int, compute_ns: int | None = None) -> None:
        ...


MAX_COMMAND_AGE = Param("max_command_age", "int", 2, "oldest command (in cycles) still applied", lo=0, hi=1000,
                        read_only=True)
RT_PRIORITY = Param("rt_priority", "int", 0, "SCHED_FIFO priority of the cycle thread (0: default policy)", lo=0,
                    hi=99, read_only=True)
CPU_AFFINITY = Param("cpu_affinity", "int[]", [-1], "CPUs for the cycle thread ([-1]: any)", lo=-1, hi=4095,
                     read_only=True)
MIN_SUBSCRIBERS = Param("min_subscribers", "int", 0, "hold the first state until joint_states has this many readers",
                        lo=0, hi=100, read_only=True)
QOS_RELIABLE = Param("qos_reliable", "bool", True, "reliable (true) or best-effort cyclic topics", read_only=True)
PUBLISH_RATE_HZ = Param("publish_rate_hz", "double", 1000.0, "realtime, controllers in this cycle (composed, split): "
                        "publish joint_states, motor_states, tau_d and motor_torque_cmd every "
                        "ceil(rate_hz / publish_rate_hz)th cycle, for live readers (0: every cycle); the flight "
                        "recorder keeps every cycle. Split publishes the states every cycle (the impedance process "
                        "runs on them); lockstep and the topic path publish every cycle", unit="Hz", lo=0.0,
                        read_only=True)
"""Parameters every joint host declares alike."""


def publish_decimation(rate_hz: float, publish_rate_hz: float) -> int:
    """Publish every this many cycles so that the cyclic topics go out at most at
    ``publish_rate_hz`` (0, or at least the control rate: every cycle)."""
    if publish_rate_hz <= 0.0 or publish_rate_hz >= rate_hz:
        return 1
    return int(math.ceil(rate_hz / publish_rate_hz - 1e-9))


class SystemFileContext:
    """The system file a joint host's derived parameter defaults come from."""

    def __init__(self, values: dict[str, Any]) -> None:
        self.v = values

    @cached_property
    def system(self) -> SystemConfig:
        return load_system(resolve_config(self.v["system_file"], "systems"))


PACER_KEYS = ("stalls_over_5ms", "missed_ticks", "gc_runs", "jitter_p50_us", "jitter_p99_us", "jitter_p999_us",
              "jitter_max_us")


class JointHostNode(ManagedNode):
    """Base of the nodes that own a joint's cycle (see the module docstring).  A subclass
    calls :meth:`init_host` from its constructor and :meth:`start_cycle` /
    :meth:`stop_cycle` from its lifecycle; :meth:`make_source` gives the host's command
    source."""

    def init_host(self, names: Sequence[str], tau_m_max: np.ndarray, rate_hz: float, *, lockstep: bool,
                  max_age: int, watchdog_cycles: int, reliable: bool, min_subscribers: int, rt_priority: int,
                  cpu_affinity: Sequence[int], spin_us: float = 10.0, publish_rate_hz: float = 0.0,
                  integrate_on_answer: bool = True, lockstep_timeout: float = 2.0,
                  subscribe_commands: bool = True) -> None:
        self.names = list(names)
        self.n = len(self.names)
        self.rate_hz = float(rate_hz)
        self.T = 1.0 / self.rate_hz
        self.lockstep = bool(lockstep)
        self.min_subscribers = int(min_subscribers)
        #: cycles per publish of the cyclic topics (realtime, controllers in this cycle)
        self.publish_every = 1 if self.lockstep else publish_decimation(self.rate_hz, float(publish_rate_hz))
        self.rt_priority, self.cpu_affinity = int(rt_priority), [int(c) for c in cpu_affinity if int(c) >= 0]
        self.integrate_on_answer, self.lockstep_timeout = bool(integrate_on_answer), float(lockstep_timeout)
        self.order = JointOrder(self.names)
        self._w_link, self._w_motor = JointStateWriter(self.names), JointStateWriter(self.names)
        self._clock_msg = Clock()
        # the stamps of the cycles, shared by the joint and the command rule (started with the cycle)
        self.cycle_clock = CycleClock(self.rate_hz)
        self.gate = CommandGate(self.n, tau_m_max, self.rate_hz, int(max_age), int(watchdog_cycles),
                                clock=self.cycle_clock)
        self.gate.on_trip = self.on_trip
        self.pacer = Pacer(self.rate_hz, spin_us=spin_us)
        self.wait: Lockstep | Paced = Lockstep() if self.lockstep else Paced(self.pacer)
        self.pub_link = self.create_publisher(JointState, topics.JOINT_STATES, qos.control_pub(reliable))
        self.pub_motor = self.create_publisher(JointState, topics.MOTOR_STATES, qos.control_pub(reliable))
        # lockstep: the joint's time is the stack's (use_sim_time)
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK) if self.lockstep else None
        self._cmd_sub = (self.create_subscription(JointState, topics.MOTOR_TORQUE_CMD, self._on_cmd,
                                                  qos.control(reliable)) if subscribe_commands else None)
        self.chain: ControllerChain | None = None
        self.ports: tuple[ImpedancePort | None, TorquePort] | None = None
        self.host: JointHost | None = None
        self._thread: threading.Thread | None = None
        self.cycling = threading.Event()   # set once the cycle runs (after min_subscribers)
        #: the flight recorder this process's recorder node attaches (every cycle, before decimation)
        self.flight: Any = None

    # -- the controllers in this cycle ----------------------------------------------------------
    def attach(self, impedance: ImpedancePort | None, torque: TorquePort) -> None:
        """Run the controller nodes' stages in this node's cycle
        (:class:`~svea_control.runtime.ControllerChain`): each state is answered in process
        and the state, tau_d and the command are published through the nodes' publishers
        (``impedance`` None: split, tau_d by topic from the impedance process).  Replaces
        the topic path; call before the cycle starts.  The command subscription goes: the
        commands on the topic are this cycle's own, published for observers."""
        self.ports = (impedance, torque)
        if self._cmd_sub is not None:
            self.destroy_subscription(self._cmd_sub)
            self._cmd_sub = None
        if impedance is None:
            self.chain = ControllerChain(torque.tau_d_ext, None, torque.stage, torque.signal, None, self.n)
        else:
            self.chain = ControllerChain(impedance.stage, impedance.signal, torque.stage, torque.signal,
                                         impedance.q_d_at, self.n)

    def controllers_enabled(self) -> bool:
        """Whether the attached controllers (if any) are enabled."""
        if self.ports is None:
            return True
        imp, tq = self.ports
        return bool(tq.enabled and (imp is None or imp.enabled))

    def make_source(self, deferred: bool = False) -> ControllerChain | AnsweredByTopic:
        """The attached chain, or the graph by topic."""
        if self.chain is not None:
            return self.chain
        return AnsweredByTopic(self.publish_state, self.wait, spin_s=self.pacer.spin,
                               integrate_on_answer=self.integrate_on_answer, lockstep_timeout=self.lockstep_timeout,
                               deferred=deferred)

    def make_host(self, joint: HostedJoint, deferred: bool = False, ready: Any = None, idle: Any = None,
                  lock: threading.Lock | None = None) -> JointHost:
        """The host of ``joint`` with this node's command source (``deferred``: the joint
        sends the answers by topic itself)."""
        self.host = JointHost(joint, self.gate, self.wait, self.make_source(deferred), on_cycle=self._on_cycle,
                              ready=ready, idle=idle, lock=lock)
        return self.host

    # -- the cycle thread ------------------------------------------------------------------------
    def start_cycle(self) -> None:
        assert self.host is not None, "make_host() before start_cycle()"
        self.host.stopping.clear()
        self.cycling.clear()
        self._thread = threading.Thread(target=self._loop, name=f"{self.get_name()}-cycle", daemon=True)
        self._thread.start()

    def stop_cycle(self) -> None:
        if self.host is not None:
            self.host.stop()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def _loop(self) -> None:
        host = self.host
        try:
            if not self.lockstep:   # lockstep has no deadlines: scheduling and the GC stay as they are
                try:
                    applied = self.pacer.start(self.rt_priority, self.cpu_affinity)
                    if self.rt_priority > 0 or self.cpu_affinity:
                        self.get_logger().info(f"cycle thread: {applied}")
                except RealtimeError as exc:
                    self.gate.counts["rt_refused"] = 1
                    self.get_logger().error(f"cycle thread keeps default scheduling: {exc}")
                    self.pacer.start()
            if not self.before_cycle():
                return
            while self.pub_link.get_subscription_count() < self.min_subscribers and not host.stopping.is_set():
                time.sleep(0.01)
            self.cycling.set()
            host.run(start=self._start_clock)
            self.finished_cycle()
        except Exception as exc:  # noqa: BLE001 - the context goes away under us at shutdown
            if not host.stopping.is_set() and rclpy.ok(context=self.context):
                self.get_logger().error(f"cycle stopped: {exc!r}")
                self.cycle_failed(exc)
                raise

    def before_cycle(self) -> bool:
        """In the cycle thread, before the first cycle (a drive's bring-up); False: no cycle runs."""
        return True

    def finished_cycle(self) -> None:
        """After the loop ended (stopped, or the joint finished)."""

    def cycle_failed(self, exc: Exception) -> None:
        """In the cycle thread, when an error ended the cycle: leave the joint safe (the
        hardware node commands zero torque and disables it)."""

    def _start_clock(self) -> None:
        """The first tick: the start time of the stamps, once.  Realtime: the node's clock
        (system time).  Lockstep: 0, since the joint is the clock (``/clock`` carries its
        cycle stamps, which every other node follows with ``use_sim_time``)."""
        now = 0 if self.lockstep else self.get_clock().now().nanoseconds
        if self.cycle_clock.start(now):
            self.get_logger().info(f"cycle 0 stamped {self.cycle_clock.start_ns * 1e-9:.6f} s "
                                   f"({'/clock' if now == 0 else 'ROS time'})")

    # -- publishing --------------------------------------------------------------------------------
    def publish_state(self, r: JointReading) -> None:
        """``/clock`` (lockstep), ``motor_states`` and ``joint_states`` of reading ``r``."""
        ns = r.stamp_ns
        if self.pub_clock is not None:
            self._clock_msg.clock = ns_to_stamp(ns)
            self.pub_clock.publish(self._clock_msg)
        self.pub_motor.publish(self._w_motor.fill(ns, r.theta, r.thetadot, r.tau_m))
        self.pub_link.publish(self._w_link.fill(ns, r.q, r.qdot, r.tau_j))

    def _on_cycle(self, res: CycleResult) -> None:
        """In process: every cycle to the flight recorder (if one is attached), and the state
        and the controllers' outputs every ``publish_every``th cycle, the state every cycle in
        split (by topic the state went out before the answer was waited for)."""
        if self.ports is None:
            return
        r, o = res.reading, res.out
        imp, tq = self.ports
        fl = self.flight
        if fl is not None:
            ob = tq.observer if fl.observer_due(o.tau_m is not None) else None
            fl.record(res, r.stamp_ns if self.lockstep else time.time_ns(),
                      None if ob is None else (ob.G, ob.excess, ob.alpha))
        if r.k % self.publish_every:
            if imp is None:          # split: the impedance process runs on every state
                self.publish_state(r)
            return
        self.publish_state(r)
        t0, chain_ns = res.read_ns, res.command_ns - res.read_ns   # the whole chain, both laws
        if imp is not None:
            imp.publish_output(r.stamp_ns, o.q_d, o.tau_d, o.tau_d_dot, t0, chain_ns)
        if o.tau_m is not None:
            tq.publish_command(r.stamp_ns, o.tau_m, t0, chain_ns)

    # -- commands by topic ---------------------------------------------------------------------------
    def _on_cmd(self, msg: JointState) -> None:
        now = time.monotonic()
        try:
            cmd = TorqueCommand(*read_torque_command(msg, self.n, order=self.order))
            self.gate.check(cmd)
        except (MessageError, CommandRefused) as exc:
            self.gate.counts["rejected"] += 1
            self.get_logger().warning(f"motor_torque_cmd refused: {exc}", throttle_duration_sec=1.0)
            return
        if self.host is not None:
            self.host.admit(cmd, now)
        else:
            self.gate.admit(cmd, now)
        self.deliver(cmd)

    def deliver(self, cmd: TorqueCommand) -> None:
        """A valid command has been admitted (the CAN joint sends it at once)."""

    def on_trip(self, reason: str) -> None:
        """The watchdog latched safe torque off."""
        self.get_logger().error(f"watchdog: {reason}: safe torque off (call ~/enable to resume)")

    # -- diagnostics -----------------------------------------------------------------------------------
    def pacer_stats(self) -> dict[str, Any]:
        """The cycle thread's wake-ups (realtime): late fraction, skipped ticks, jitter."""
        if self.lockstep:
            return {}
        st = self.pacer.stats()
        return {"wake_late_fraction": st["late_fraction"],   # cycles that woke more than a period late
                **{k: st[k] for k in PACER_KEYS}}

    def timing_counts(self) -> dict[str, Any]:
        """The command rule's counters (:meth:`CommandGate.timing_counts`), the topic
        source's and the pacer's, and ``no_state``: cycles whose joint sent no state (a CAN
        joint's frames that missed the receive budget)."""
        c = self.gate.timing_counts()
        if self.host is not None:
            c["no_state"] = self.host.cycle.counts["no_state"]
            if isinstance(self.host.source, AnsweredByTopic):
                c.update(self.host.source.counts)
        return {**c, **self.pacer_stats()}
