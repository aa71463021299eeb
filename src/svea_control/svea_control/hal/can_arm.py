"""N elastic joints on one CAN bus behind the cycle's joint interface.

:class:`CanArm` is :class:`~svea_control.runtime.joint.JointInterface` for an arm whose
joints each run the profile's exchange at their own node ID (:class:`~.can_joint.CanJoint`
over a port of :class:`~.arm_bus.ArmBus`).  Each cycle every joint sends its part (the
shared sync once, each joint's fallback command where needed), the merged shared frames go
out (a broadcast command that doubles as the sync), then every joint's state is collected
by the same deadline.  The reading is the arm's only when every joint's state arrived and
passed its checks: a cycle with any joint missing has no reading.

Faults stay per joint and stop the arm: when one joint faults (silent, implausible, a device
fault, no heartbeat, bus-off), every other joint is latched too, so zero torque reaches
every motor; :attr:`fault` names the joint that caused it.  Enabling runs every joint's
handshake together and succeeds only when all complete.  No rclpy here: the hardware node
hosts it.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from ..runtime.clock import CycleClock
from ..runtime.joint import JointReading
from .arm_bus import ArmBus
from .can_joint import CanJoint
from .joint_bus import JointBus
from .profile import CanProfile


class CanArm:
    """The joints ``names`` (profiles ``profiles``, each at its node) on ``arm_bus`` (see
    the module docstring); ``tau_m_max`` and ``K_j`` per joint, the rest as
    :class:`~.can_joint.CanJoint`'s."""

    def __init__(self, arm_bus: ArmBus, names: Sequence[str], rate_hz: float, tau_m_max: Sequence[float],
                 K_j: Sequence[float], *, silent_cycles: int = 10, stamps: CycleClock | None = None,
                 **kwargs: object) -> None:
        self.arm_bus, self.names = arm_bus, tuple(names)
        self.n = len(self.names)
        if not (len(arm_bus.profiles) == len(tau_m_max) == len(K_j) == self.n):
            raise ValueError(f"{self.n} joints need {self.n} profiles, tau_m_max and K_j")
        self.stamps = stamps if stamps is not None else CycleClock(rate_hz)
        self.rate_hz = float(rate_hz)
        self.finished = False
        self.buses: list[JointBus] = []
        self.joints: list[CanJoint] = []
        for i, (prof, port) in enumerate(zip(arm_bus.profiles, arm_bus.ports)):
            jb = JointBus(port, prof, silent_cycles=silent_cycles)
            jb.shared_tx = lambda fr, vals, i=i: arm_bus.shared(i, fr, vals)
            j = CanJoint(jb, rate_hz, float(tau_m_max[i]), float(K_j[i]), stamps=self.stamps, **kwargs)
            j.on_fault = lambda reason, i=i: self._joint_fault(i, reason)
            j.on_enabled = lambda: self._joint_enabled()
            self.buses.append(jb)
            self.joints.append(j)
        self.on_fault: Callable[[str], None] = lambda reason: None
        self.on_enabled: Callable[[], None] = lambda: None
        self.fault_joint = -1        # the joint whose fault stopped the arm
        self._why = ""
        self.counts = {"no_state": 0}
        self._stopping = False
        self._fb: np.ndarray | None = None     # this cycle's fallback, once asked
        self._fb_asked = False

    @property
    def profiles(self) -> tuple[CanProfile, ...]:
        return self.arm_bus.profiles

    # -- the joint interface ----------------------------------------------------------------------
    @property
    def k(self) -> int:
        return self.joints[0].k

    @k.setter
    def k(self, k: int) -> None:
        for j in self.joints:
            j.k = k

    def stamp(self, k: int | None = None) -> int:
        return self.joints[0].stamp(k)

    def skip(self, m: int) -> None:
        for j in self.joints:
            j.skip(m)

    @property
    def sto_source(self) -> Callable[[], bool]:
        return self.joints[0].sto_source

    @sto_source.setter
    def sto_source(self, f: Callable[[], bool]) -> None:
        for j in self.joints:
            j.sto_source = f

    def prepare(self, t_tick: float | None, fallback: Callable[[], np.ndarray | float | None] | float | None) -> None:
        """As :meth:`CanJoint.prepare`, the fallback a vector (one torque per joint), asked
        at most once per cycle."""
        fb = fallback if callable(fallback) else (lambda: fallback)
        self._fb_asked = False
        for i, j in enumerate(self.joints):
            j.prepare(t_tick, lambda i=i, fb=fb: self._fallback_at(i, fb))

    def _fallback_at(self, i: int, fb: Callable[[], np.ndarray | float | None]) -> float | None:
        if not self._fb_asked:
            v = fb()
            self._fb = None if v is None else np.broadcast_to(np.asarray(v, dtype=float).reshape(-1), (self.n,))
            self._fb_asked = True
        return None if self._fb is None else float(self._fb[i])

    def read(self) -> JointReading | None:
        """Every joint's cycle sent, then every joint's state collected; None unless all arrived."""
        self._open()
        held = [j.begin() for j in self.joints]
        self.arm_bus.flush()
        rs = [j.finish(t) for j, t in zip(self.joints, held)]
        if any(r is None for r in rs):
            self.counts["no_state"] += 1
            return None
        r0 = rs[0]
        return JointReading(r0.k, r0.stamp_ns, *(np.concatenate([getattr(r, a) for r in rs])
                                                 for a in ("q", "qdot", "tau_j", "theta", "thetadot", "tau_m")))

    def write(self, tau_m: np.ndarray) -> None:
        """Every joint's answer to the newest reading."""
        self.answer(self.joints[0]._last_ns, tau_m)

    def answer(self, stamp_ns: int, tau_m: Sequence[float]) -> bool:
        """Each joint's answer to the reading stamped ``stamp_ns`` (see :meth:`CanJoint.answer`)."""
        ok = all([j.answer(stamp_ns, float(t)) for j, t in zip(self.joints, tau_m)])
        self.arm_bus.flush()
        return ok

    def poll(self) -> None:
        """Lockstep idle: every joint syncs and takes its answer, the cycle does not advance."""
        self._open()
        for j in self.joints:
            j.begin()
        self.arm_bus.flush()
        for j in self.joints:
            j.finish_poll()

    def _open(self, drain: bool = True) -> None:
        """Every joint's cycle opened before the shared sync goes out (:meth:`JointBus.open_cycle`)."""
        self.arm_bus.begin_cycle()
        for jb in self.buses:
            jb.open_cycle(drain)

    # -- state, faults and handshakes ---------------------------------------------------------------
    @property
    def enabled(self) -> bool:
        return all(j.enabled for j in self.joints)

    @enabled.setter
    def enabled(self, on: bool) -> None:
        for j in self.joints:
            j.enabled = bool(on)

    @property
    def seen(self) -> bool:
        """Every joint has answered at least once."""
        return all(j.seen for j in self.joints)

    @property
    def fault(self) -> str:
        """'' without a fault; otherwise the joint that stopped the arm (or the bus, for a
        bus-off), and why."""
        i = self.fault_joint
        if i >= 0 and self.joints[i].fault:
            return self._why
        for name, j in zip(self.names, self.joints):
            if j.fault:
                return f"{name}: {j.fault}"
        return ""

    def set_fault(self, reason: str) -> None:
        """Latch ``reason`` on every joint (zero torque everywhere)."""
        for j in self.joints:
            j.set_fault(reason)

    def _joint_fault(self, i: int, reason: str) -> None:
        if self._stopping:
            return
        self._stopping = True
        try:
            # bus-off is the bus's, not the joint's that saw it first
            why = f"the bus: {reason}" if reason == "bus-off" else f"{self.names[i]}: {reason}"
            if self.fault_joint < 0 or not self.joints[self.fault_joint].fault:
                self.fault_joint, self._why = i, why
            self.on_fault(why)
            for k, j in enumerate(self.joints):
                if k != i:
                    j.set_fault(f"stopped with the arm: {self.names[i]} faulted")
        finally:
            self._stopping = False

    def _joint_enabled(self) -> None:
        if self.enabled:
            self.on_enabled()

    def start_handshake(self, what: str) -> None:
        """Every joint's ``enable``, ``disable`` or ``reset`` sequence, together."""
        if what in ("enable", "reset"):
            self.fault_joint = -1
        for j in self.joints:
            j.start_handshake(what)

    @property
    def handshake_result(self) -> tuple[str, bool, str] | None:
        """(what, success, message) once every joint's handshake ended; the message names
        the joints that failed."""
        rs = [j.handshake_result for j in self.joints]
        if any(r is None for r in rs) or len({r[0] for r in rs}) != 1:
            return None
        bad = [f"{n}: {r[2]}" for n, r in zip(self.names, rs) if not r[1]]
        return rs[0][0], not bad, "; ".join(bad) if bad else rs[0][2]

    def stop(self) -> None:
        """Zero torque and the disable fields on every joint, sent once."""
        self._open(drain=False)
        for j in self.joints:
            j.stop()
        self.arm_bus.flush()

    def joint_counts(self) -> dict[str, int]:
        """Every joint's cycle and bus counters, named ``<joint>.<counter>``."""
        out: dict[str, int] = dict(self.counts)
        for name, j, jb in zip(self.names, self.joints, self.buses):
            out.update({f"{name}.{k}": v for k, v in j.counts.items()})
            out.update({f"{name}.can_{k}": v for k, v in jb.counts.as_dict().items()})
        return out
