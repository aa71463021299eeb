"""The two controllers as stages of one cycle, ROS-free.

A stage holds one control law of :mod:`svea_control.core` and what the cycle
needs around it: its gains handed over at a cycle boundary (:class:`Handover`),
enable / disable / reset requests from the executor thread applied at the next
cycle, and its counters.  The nodes own the stages (for parameters, services and
diagnostics); whoever runs the cycle -- a topic callback, the joint host's cycle
thread, the offline simulator -- calls ``begin`` and ``update`` once per cycle.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from ..core.impedance import ImpedanceController
from ..core.observer import PassivityObserver
from ..core.params import ImpedanceGains, SignalChainParams, TorqueGains
from ..core.signals import JointEstimate
from ..core.torque import TorqueController, TorqueLoopInput
from .handover import Handover

G = TypeVar("G")


@dataclass(frozen=True)
class Tuning(Generic[G]):
    """A gain and filter change: both apply at the same cycle boundary (None: unchanged)."""

    gains: G | None = None
    signal: SignalChainParams | None = None


class _Requests:
    """Enable / disable / reset asked for by the executor thread, done by the cycle."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._enable: bool | None = None
        self._reset = False

    def enable(self, on: bool) -> None:
        with self._lock:
            self._enable = on

    def reset(self) -> None:
        with self._lock:
            self._reset = True

    def take(self) -> tuple[bool | None, bool]:
        if self._enable is None and not self._reset:
            return None, False
        with self._lock:
            out = (self._enable, self._reset)
            self._enable, self._reset = None, False
        return out


class _Stage:
    """What both stages output when disabled: zero, as an array of N joints, or 0.0 while
    the stage runs in a scalar chain (one joint, in floats)."""

    _n: int
    _zero: np.ndarray | float

    @property
    def scalar(self) -> bool:
        """True while the stage takes and returns floats."""
        return type(self._zero) is float

    @scalar.setter
    def scalar(self, on: bool) -> None:
        self._zero = 0.0 if on else np.zeros(self._n)


class TorqueStage(_Stage):
    """The inner torque loop (10)/(12), (16)/(18), (43)/(37) or (44) for one cycle.

    Disabled, it commands zero (safe torque off) while its filters stay warm;
    enabling resets the integrators.  A non-finite output is counted, the law is
    reset and zero is commanded.  Gain changes are bumpless: the law's integrator
    absorbs the output step (:meth:`TorqueController.set_gains` with this cycle's input).
    """

    def __init__(self, ctrl: TorqueController, dt: float, enabled: bool = True,
                 observer: PassivityObserver | None = None) -> None:
        self.ctrl = ctrl
        self.dt = dt
        self.enabled = enabled
        self.tuning: Handover[Tuning[TorqueGains]] = Handover()
        self.requests = _Requests()
        self.counts = {"nonfinite_output": 0, "passivity_stops": 0}
        self._gains: TorqueGains | None = None
        self._n = ctrl.actuator.n
        self._zero = np.zeros(self._n)
        #: the online passivity observer (core/observer.py), fed when ``update`` gets q_d;
        #: ``K_p`` is the impedance stiffness it assumes when ``update`` is not given one
        self.observer = observer
        self.K_p = np.zeros(ctrl.actuator.n)

    @property
    def gains(self) -> TorqueGains:
        return self.ctrl.gains

    def begin(self) -> SignalChainParams | None:
        """Start a cycle: take requests and handed-over tuning; returns the new
        signal-chain parameters to apply before this cycle's update (or None)."""
        enable, reset = self.requests.take()
        if enable is not None:
            if enable and not self.enabled:
                self.ctrl.reset()
                if self.observer is not None:
                    self.observer.restart()
            self.enabled = enable
        if reset:
            self.ctrl.reset()
        t = self.tuning.take()
        if t is None:
            return None
        if t.gains is not None:
            self._gains = t.gains
        return t.signal

    def update(self, est: JointEstimate, tau_d: np.ndarray, tau_d_dot: np.ndarray, q_d: np.ndarray | None = None,
               K_p: np.ndarray | None = None) -> np.ndarray:
        """tau_m for this cycle; advances the law's states by one period.

        With ``q_d`` (and the impedance's ``K_p``, else :attr:`K_p`) the passivity
        observer takes this sample first; its reaction adds damping to tau_d (``damp``)
        or disables the law (``stop``, latched until enabled again)."""
        obs = self.observer
        if obs is not None and q_d is not None:
            if K_p is None:
                K_p = float(self.K_p[0]) if type(q_d) is float else self.K_p
            obs.observe(est.q, est.qdot, est.tau_j, q_d, K_p)
            if obs.stop_requested:
                obs.stop_requested = False
                if self.enabled:
                    self.enabled = False
                    self.counts["passivity_stops"] += 1
            elif obs.params.reaction == "damp" and self.enabled:
                d, d_dot = obs.damping(est.qdot, est.qddot)
                tau_d, tau_d_dot = tau_d + d, tau_d_dot + d_dot
        inp = TorqueLoopInput(est, tau_d, tau_d_dot)
        if self._gains is not None:
            self.ctrl.set_gains(self._gains, inp)
            self._gains = None
        if not self.enabled:
            return self._zero
        tau_m = self.ctrl.step(inp, self.dt)
        if not (math.isfinite(tau_m) if type(tau_m) is float else np.isfinite(tau_m).all()):
            self.counts["nonfinite_output"] += 1
            self.ctrl.reset()
            return self._zero
        return tau_m


class ImpedanceStage(_Stage):
    """The impedance law (6) for one cycle: tau_d and d(tau_d)/dt.

    Disabled, it outputs tau_d = 0.  The law is static: a gain change applies at
    the next cycle with nothing to carry over."""

    def __init__(self, law: ImpedanceController, enabled: bool = True) -> None:
        self.law = law
        self.enabled = enabled
        self.tuning: Handover[Tuning[ImpedanceGains]] = Handover()
        self.requests = _Requests()
        self.restart_chain = False  # set by begin() when a reset asks the signal chain to start over
        self._n = law.gains.n
        self._zero = np.zeros(self._n)

    @property
    def gains(self) -> ImpedanceGains:
        return self.law.gains

    @property
    def K_p(self) -> np.ndarray | float:
        """The stiffness in force, as the law evaluates it (a float for one joint)."""
        return self.law.K_p

    def begin(self) -> SignalChainParams | None:
        """Start a cycle: take requests and tuning; returns new signal parameters or None."""
        enable, reset = self.requests.take()
        if enable is not None:
            self.enabled = enable
        self.restart_chain = reset
        t = self.tuning.take()
        if t is None:
            return None
        if t.gains is not None:
            self.law.set_gains(t.gains)
        return t.signal

    def update(self, est: JointEstimate, q_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(tau_d, d tau_d / dt) of (6) for this cycle."""
        if not self.enabled:
            return self._zero, self._zero
        law = self.law
        return law.tau_d(est.q, est.qdot, q_d), law.tau_d_dot(est.q, est.qdot, est.qddot)


class ExternalTauD:
    """tau_d computed in another process (the split deployment): the newest received,
    used by a cycle whose state is at most ``max_age`` cycles newer than the state it
    answers.  Offered from the executor thread, read by the cycle."""

    def __init__(self, n: int, rate_hz: float, max_age: int) -> None:
        self.n, self.rate_hz, self.max_age = n, float(rate_hz), int(max_age)
        self._latest: tuple[int, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.counts = {"tau_d_used": 0, "tau_d_too_old": 0, "tau_d_missing": 0, "tau_d_ahead": 0}
        self.ages: list[int] = [0] * (max_age + 2)   # histogram of the ages used; the last bin: too old

    def offer(self, stamp_ns: int, tau_d: np.ndarray, tau_d_dot: np.ndarray, q_d: np.ndarray) -> None:
        """A validated tau_d message (a newer stamp replaces an older one; an older is ignored)."""
        cur = self._latest
        if cur is None or stamp_ns > cur[0]:
            self._latest = (int(stamp_ns), tau_d, tau_d_dot, q_d)   # one reference swap: atomic under the GIL

    def clear(self) -> None:
        """Forget the tau_d received (the joint restarted: its stamps start over)."""
        self._latest = None

    def judge(self, stamp_ns: int) -> tuple[str, int]:
        """The tau_d age rule, for the state at ``stamp_ns``: ("used", age) for the newest
        tau_d at most ``max_age`` cycles older than the state, else "missing" (none yet),
        "ahead" (it answers a state not read yet: never applied early) or "too_old";
        nothing counted."""
        return self._judge(self._latest, stamp_ns)

    def _judge(self, cur: tuple[int, np.ndarray, np.ndarray, np.ndarray] | None, stamp_ns: int) -> tuple[str, int]:
        if cur is None:
            return "missing", 0
        if stamp_ns < cur[0]:
            return "ahead", 0
        age = int(round((stamp_ns - cur[0]) * self.rate_hz * 1e-9))
        return ("too_old" if age > self.max_age else "used"), age

    def at(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(tau_d, d tau_d / dt, q_d) to use for the state at ``stamp_ns`` (:meth:`judge`),
        or None; counted."""
        cur = self._latest          # one read: offer() may swap it meanwhile
        verdict, age = self._judge(cur, stamp_ns)
        self.counts[f"tau_d_{verdict}"] += 1
        if verdict == "too_old":
            self.ages[-1] += 1
        if verdict != "used":
            return None
        self.ages[age] += 1
        return cur[1], cur[2], cur[3]

    def age_p99(self) -> float:
        """99th percentile of the ages used [cycles] (too-old counted above max_age)."""
        total = sum(self.ages)
        if not total:
            return float("nan")
        acc = 0
        for a, c in enumerate(self.ages):
            acc += c
            if acc >= 0.99 * total:
                return float(a)
        return float(len(self.ages) - 1)
