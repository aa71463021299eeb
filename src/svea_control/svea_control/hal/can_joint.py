"""One elastic joint on a CAN bus behind the cycle's joint interface.

:class:`CanJoint` is :class:`~svea_control.runtime.joint.JointInterface` for the
host side of the profile's cyclic exchange (:class:`~.joint_bus.JointBus`):

* ``read()`` starts the cycle (the sync, plus the fallback command when the answer
  to the last state did not go out), collects the state frames until the receive
  deadline, checks them and returns the cycle's :class:`JointReading`, or None;
* ``write(tau_m)`` sends the answer to that state at once, so that it applies over
  the period that has just begun; where the command doubles as the sync, the answer
  goes out with the next sync and applies over the period after.

What reaches the motor is zero unless the joint is enabled (the profile's enable
handshake completed) and free of faults, and is clamped to ``tau_m_max``.  Faults
(latched until the next enable): a state that is not finite, an encoder step above
``max_step`` in one cycle, |tau_j| above ``tau_j_limit``, a device fault indication,
a joint that sends no complete state for the bus's ``silent_cycles`` (after it has
answered once), no heartbeat, bus-off.  No rclpy here: the hardware node hosts it.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Callable

import numpy as np

from ..runtime.clock import CycleClock
from ..runtime.joint import JointReading
from .joint_bus import Handshake, JointBus, JointSample


class CanJoint:
    """The joint of ``bus`` (see the module docstring).

    :param rate_hz: cycle rate; the state of cycle k is stamped ``stamps.stamp(k)``;
    :param tau_m_max: motor torque limit [Nm] (clamp);
    :param K_j: joint stiffness [Nm/rad], for tau_j = K_j * deflection where the profile
        sends a deflection instead of a torque;
    :param rx_budget: fraction of the period after the tick to wait for the state frames;
    :param max_step: largest plausible encoder step in one cycle [rad];
    :param tau_j_limit: largest plausible |tau_j| [Nm];
    :param lockstep_timeout: lockstep (tests): wait this long [s] for each state instead of
        a deadline within the period, and never send a command at the sync (None: realtime);
    :param stamps: the host's cycle stamps (None: from 0).
    """

    n = 1

    def __init__(self, bus: JointBus, rate_hz: float, tau_m_max: float, K_j: float, *, rx_budget: float = 0.6,
                 max_step: float = 0.05, tau_j_limit: float | None = None, lockstep_timeout: float | None = None,
                 clock: Callable[[], float] = time.monotonic, stamps: CycleClock | None = None) -> None:
        self.bus, self.clock = bus, clock
        self.stamps = stamps if stamps is not None else CycleClock(rate_hz)
        self.rate_hz = float(rate_hz)
        self.T = 1.0 / self.rate_hz
        self.tau_m_max, self.K_j = float(tau_m_max), float(K_j)
        self.rx_budget, self.max_step = float(rx_budget), float(max_step)
        self.tau_j_limit = float(tau_j_limit) if tau_j_limit else 3.0 * self.tau_m_max
        self.lockstep_timeout = lockstep_timeout
        self.k = 0                   # the cycle whose state comes next
        self.finished = False        # a real joint never finishes (the host stops it)
        self.enabled = False
        self.fault = ""
        #: safe torque off from the host's command rule (its watchdog); :attr:`sto` also
        #: holds a flag set here
        self.sto_source: Callable[[], bool] = lambda: False
        self._sto = False
        self.seen = False            # the joint has answered at least once
        self.on_fault: Callable[[str], None] = lambda reason: None
        self.on_enabled: Callable[[], None] = lambda: None
        self.counts = {"no_state": 0, "faults": 0, "implausible": 0, "clamped": 0, "sent_on_answer": 0,
                       "sent_at_sync": 0}
        self.tx = threading.Lock()   # read() and a command callback both send
        self._t_tick: float | None = None
        self._fallback: Callable[[], np.ndarray | float | None] = lambda: None
        self._applied = 0.0          # the motor torque sent for the current period
        self._last_ns = -1           # stamp of the newest reading
        self._sent_for = -2          # stamp whose answer was sent
        self._q_prev: float | None = None
        self._gap = 1                # periods since the previous reading (more after skipped ticks)
        self._handshake: tuple[str, Handshake] | None = None
        self.handshake_result: tuple[str, bool, str] | None = None

    # -- the joint interface ----------------------------------------------------------------------
    def stamp(self, k: int | None = None) -> int:
        return self.stamps.stamp(self.k if k is None else k)

    def skip(self, m: int) -> None:
        """``m`` ticks passed without a cycle (the host woke late): no sync went out, the
        joint held what it had; the cycle counter moves on with the joint's time, and the
        next reading spans that many more periods."""
        self.k += m
        self._gap += m

    @property
    def sto(self) -> bool:
        """Safe torque off: zero reaches the motor, whatever answers."""
        return self._sto or self.sto_source()

    @sto.setter
    def sto(self, on: bool) -> None:
        self._sto = bool(on)

    def prepare(self, t_tick: float | None,
                fallback: Callable[[], np.ndarray | float | None] | float | None) -> None:
        """Before :meth:`read`: the cycle's scheduled tick (the receive deadline is
        ``rx_budget`` of a period after it; None: after the sync), and the command for the
        sync to carry when the last state was not answered in time (None: zero), or the
        callable that gives it (asked only then)."""
        self._t_tick = t_tick
        self._fallback = fallback if callable(fallback) else (lambda: fallback)

    def _fallback_value(self) -> float | None:
        fb = self._fallback()
        if fb is None:
            return None
        return float(np.asarray(fb, dtype=float).reshape(-1)[0])

    def read(self) -> JointReading | None:
        """Sync, collect and check cycle k's state; None when none usable arrived (the
        cycle still counts: k advances in realtime)."""
        return self.finish(self.begin())

    def begin(self) -> float:
        """The sending half of :meth:`read` (the sync, and the fallback command where
        needed); returns what :meth:`finish` takes.  An arm sends every joint's cycle,
        then collects every joint's state."""
        return self._send_cycle()

    def finish(self, tau_prev: float) -> JointReading | None:
        """The receiving half of :meth:`read`: collect and check cycle k's state."""
        sample = self._receive()
        self._step_handshake(sample)
        k = self.k
        self.k += 1
        if sample is None:
            self.counts["no_state"] += 1
            self._gap += 1
            why = self.bus.silent() if self.seen else ""   # before the joint ever answered: waiting
            if why:
                self.set_fault(f"joint silent: {why}")
            return None
        self.seen = True
        why = self.bus.silent()
        if why:
            self.set_fault(why)
        reason = self.implausible(sample)
        if reason:
            self.counts["implausible"] += 1
            self.set_fault(f"implausible state: {reason}")
            return None
        # an enable or fault reset in progress clears the device's fault: its indication
        # may last until the device has seen the request (the handshake checks it at the end)
        if sample.faults and not self._clearing():
            self.set_fault(f"device fault: {', '.join(sample.faults)}")
        v = sample.values
        q = v["q"]
        qdot = v.get("qdot", 0.0 if self._q_prev is None else (q - self._q_prev) * self.rate_hz / self._gap)
        tau_j = v["tau_j"] if "tau_j" in v else self.K_j * v["deflection"]
        self._q_prev, self._gap = q, 1
        ns = self.stamp(k)
        with self.tx:
            self._last_ns = ns
        return JointReading(k, ns, np.array([q]), np.array([qdot]), np.array([tau_j]), np.array([v["theta"]]),
                            np.array([v.get("thetadot", 0.0)]), np.array([tau_prev]))

    def write(self, tau_m: np.ndarray) -> None:
        """The answer to the newest reading, sent at once."""
        self.answer(self._last_ns, float(tau_m[0]))

    def answer(self, stamp_ns: int, tau_m: float) -> bool:
        """Send ``tau_m`` now if it answers the newest reading and nothing answered it yet."""
        with self.tx:
            if stamp_ns != self._last_ns or self._sent_for == stamp_ns:
                return False
            tau = self.command_value(tau_m)
            if not self.bus.send_command(tau, 0.25 * self.T):
                return False
            self._sent_for = stamp_ns
            if not self.bus.command_is_sync:   # otherwise it applies from the next sync on
                self._applied = tau
            self.counts["sent_on_answer"] += 1
            return True

    def poll(self) -> None:
        """Lockstep idle: sync and take the answer (handshakes, liveness) without
        advancing the cycle."""
        self._send_cycle()
        self.finish_poll()

    def finish_poll(self) -> None:
        """The receiving half of :meth:`poll` (after :meth:`begin`)."""
        sample = self._receive()
        self._step_handshake(sample)
        self.seen = self.seen or sample is not None

    def _send_cycle(self) -> float:
        """Sync (with the fallback command where needed); returns the motor torque the
        joint held over the period that this sync ends."""
        with self.tx:
            tau_prev = self._applied
            if self.lockstep_timeout is not None or (self._sent_for == self._last_ns >= 0 and not (self.fault or self.sto)):
                sent = None          # the answer to the last state already went out (lockstep: always)
                if self.bus.command_is_sync:   # ... or is held for this sync, which carries it
                    sent = self._applied = self.command_value(self.bus.held_tau_m)
            else:                    # late, missing, or stopped: the fallback, now
                sent = self.command_value(self._fallback_value())
                self._applied = sent
                self.counts["sent_at_sync"] += 1
            self.bus.send_cycle(sent, budget_s=0.25 * self.T)
        return tau_prev

    def _receive(self) -> JointSample | None:
        """The state by the deadline."""
        if self.lockstep_timeout is not None:
            deadline = self.clock() + self.lockstep_timeout
        else:
            deadline = (self.clock() if self._t_tick is None else self._t_tick) + self.rx_budget * self.T
        return self.bus.receive_state(deadline)

    def command_value(self, tau: float | None) -> float:
        """What may reach the motor: zero unless enabled, fault-free and not in safe torque
        off, clamped to tau_m_max."""
        if not self.enabled or self.fault or self.sto or tau is None or not math.isfinite(tau):
            return 0.0
        if abs(tau) > self.tau_m_max:
            self.counts["clamped"] += 1
            return math.copysign(self.tau_m_max, tau)
        return tau

    def implausible(self, s: JointSample) -> str:
        """Why the sample cannot be a state of this joint ('' when it can)."""
        for k, x in s.values.items():
            if not math.isfinite(x):
                return f"{k} is not finite"
        if self._q_prev is not None and abs(s.values["q"] - self._q_prev) > self.max_step * self._gap:
            return (f"q jumped {s.values['q'] - self._q_prev:+.4g} rad in {self._gap} cycle(s) "
                    f"(limit {self.max_step:g} per cycle)")
        tj = s.values.get("tau_j")
        if tj is not None and abs(tj) > self.tau_j_limit:
            return f"|tau_j| = {abs(tj):.4g} Nm above {self.tau_j_limit:g}"
        return ""

    # -- faults and handshakes ----------------------------------------------------------------------
    def set_fault(self, reason: str) -> None:
        """Latch ``reason`` (the first cause stays until cleared): zero torque from now on
        and the disable handshake."""
        if not self.fault:
            self.counts["faults"] += 1
            self.on_fault(reason)
            self.fault = reason
        self._disable()

    def _clearing(self) -> bool:
        return self._handshake is not None and self._handshake[0] in ("enable", "reset")

    def _disable(self) -> None:
        was = self.enabled
        self.enabled = False
        steps = self.bus.profile.handshake.get("disable", ())
        if steps and (was or self._handshake is None):
            self._handshake = ("disable", Handshake(steps, self.bus, self.clock))

    def start_handshake(self, what: str) -> None:
        """Run the profile's ``enable``, ``disable`` or ``reset`` (fault reset) sequence over
        the coming cycles; :attr:`handshake_result` then holds (what, success, message).
        Enabling and resetting clear the fault; a reset leaves the joint disabled."""
        self.handshake_result = None
        if what in ("enable", "reset"):
            self.fault = ""
            self._q_prev = None
        if what != "enable":
            self.enabled = False
        self._handshake = (what, Handshake(self.bus.profile.handshake.get(what, ()), self.bus, self.clock))

    def _step_handshake(self, sample: JointSample | None) -> None:
        if self._handshake is None:
            return
        what, hs = self._handshake
        hs.update(sample)
        if hs.done and not hs.error and what in ("enable", "reset") and sample is not None and sample.faults:
            hs.error = f"the device still indicates a fault: {', '.join(sample.faults)}"
        if hs.done or hs.error:
            self._handshake = None
            ok = hs.done and not hs.error
            if what == "enable":
                self.enabled = ok
                if ok:
                    self.on_enabled()
            self.handshake_result = (what, ok, hs.error or {"reset": "fault reset"}.get(what, f"{what}d"))

    def stop(self) -> None:
        """Zero torque and the disable fields, sent once (closing the bus)."""
        self.enabled = False
        dis = self.bus.profile.handshake.get("disable", ())
        for fr, fl, v in (dis[0].set if dis else ()):
            self.bus.set_host_field(fr, fl, v)
        with self.tx:
            self._applied = 0.0
            self.bus.send_cycle(0.0, budget_s=0.01, drain=False)   # nothing to read: the bus may be what failed
