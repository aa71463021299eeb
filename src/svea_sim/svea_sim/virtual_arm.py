"""The device side of N joints on one CAN bus, backed by one simulated plant of N joints
(decoupled, or the coupled links of a robot description): an arm of joint modules as
the host sees it.

Each joint is the profile's device at its node ID (:class:`~.virtual_joint.VirtualJoint`'s
handshake, fault indications, heartbeats and fault injection, one per joint); the plant is
the arm's.  On the shared sync every joint samples the same state and answers; the period
is integrated once every joint's command for it has arrived (at the next sync, with the
commands held, when one did not).  Fault injection applies to the joints named in
``fault_joints`` (all when None), so one joint can fall silent while the others answer.
"""

from __future__ import annotations

import threading
import time
from typing import Callable, Sequence

import can
import numpy as np

from svea_control.core.params import ActuatorParams
from svea_control.core.signals import quantize_float
from svea_control.hal.codec import decode
from svea_control.hal.profile import CanProfile, FrameSpec, check_bus

from .plant import FJRPlant, PlantParams
from .virtual_joint import DeviceThread, FaultInjection, VirtualJoint


class _ArmJoint(VirtualJoint):
    """One joint of the arm: the device side of its profile, the state from the arm's plant."""

    def __init__(self, arm: "VirtualArm", index: int, profile: CanProfile, faults: FaultInjection,
                 clock: Callable[[], float], lockstep: bool) -> None:
        self.arm, self.index = arm, index
        self._init_device(arm.bus, profile, faults, clock, lockstep)

    def _advance_period(self) -> None:   # the arm integrates the period for all joints
        pass

    def sensor_values(self) -> dict[str, float]:
        a, i = self.arm, self.index
        x = a.x
        tj = float(a.tau_j[i])
        q = quantize_float(float(x[0, i]), a.enc_res)
        th = quantize_float(float(x[2, i]), a.enc_res)
        return {"q": q, "qdot": float(x[1, i]), "theta": th, "thetadot": float(x[3, i]), "tau_j": tj,
                "deflection": th - q, "tau_m_actual": float(a.tau_m_applied[i]), "counter": float(self.counter)}


class VirtualArm(DeviceThread):
    """Device side of the joints ``names`` (``profiles[i]`` at its node) on ``bus``, one
    plant (see the module docstring); call :meth:`start` (a thread) or :meth:`handle` per
    frame."""

    thread_name = "virtual-arm"

    def __init__(self, bus: can.BusABC, profiles: Sequence[CanProfile], names: Sequence[str],
                 actuator: ActuatorParams, plant: PlantParams, rate_hz: float, q0: Sequence[float] | None = None,
                 substeps: int | None = None, faults: FaultInjection | None = None,
                 fault_joints: Sequence[str] | None = None, clock: Callable[[], float] = time.monotonic,
                 encoder_resolution: float = 0.0, lockstep: bool = False) -> None:
        n = len(profiles)
        if not (actuator.n == len(names) == n):
            raise ValueError(f"{n} profiles for {len(names)} joint names and an actuator of {actuator.n} joints")
        check_bus(profiles, names)
        if profiles[0].sync_frame is None or not profiles[0].sync_frame.shared:
            raise ValueError(f"profile {profiles[0].name}: an arm on one bus needs a shared sync (a field-less "
                             "sync, or a shared command that doubles as the sync)")
        unknown = set(fault_joints or ()) - set(names)
        if unknown:
            raise ValueError(f"fault_joints: no joint {', '.join(sorted(unknown))} (joints: {', '.join(names)})")
        self.bus, self.names, self.n = bus, tuple(names), n
        self.plant = FJRPlant(actuator, plant)
        self.T = 1.0 / rate_hz
        self.substeps = substeps or self.plant.substeps_for(self.T)
        self.x = self.plant.rest_state(np.zeros(n) if q0 is None else np.asarray(q0, dtype=float))
        self.tau_j = self.plant.tau_j(self.x)
        self.enc_res = encoder_resolution
        self.tau_ext = np.zeros(n)
        self.tau_ext_at: Callable[[int], np.ndarray] | None = None   # external torques at sync k (0-based)
        self.tau_m_applied = np.zeros(n)
        self.faults = faults or FaultInjection()
        chosen = set(names if fault_joints is None else fault_joints)
        self.joints = [_ArmJoint(self, i, p, self.faults if names[i] in chosen else FaultInjection(), clock,
                                 lockstep) for i, p in enumerate(profiles)]
        self.lockstep = bool(lockstep)
        self.lock = threading.Lock()
        self._targets: dict[int, list[tuple[_ArmJoint, FrameSpec]]] = {}
        for j in self.joints:
            for f in j.profile.sent_by("host"):
                self._targets.setdefault(f.can_id, []).append((j, f))
        self._sync_id = profiles[0].sync_frame.can_id
        self.syncs = 0
        self.periods = 0
        self._advanced = False
        self._started = False
        self._commanded: set[int] = set()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def sent(self) -> int:
        return sum(j.sent for j in self.joints)

    def _advance(self) -> None:
        """x_k -> x_{k+1}, every joint's command held over the period (zero where disabled)."""
        if self.tau_ext_at is not None:
            self.tau_ext = np.asarray(self.tau_ext_at(self.periods if self.lockstep else self.syncs - 1),
                                      dtype=float).reshape(self.n)
        lim = self.plant.actuator.tau_m_max
        tau = np.array([j.tau_m_cmd if j.enabled and not j.faults.fault else 0.0 for j in self.joints])
        self.tau_m_applied = np.clip(tau, -lim, lim)
        self.x = self.plant.step(self.x, self.tau_m_applied, self.tau_ext, self.T / self.substeps, self.substeps)
        self.tau_j = self.plant.tau_j(self.x)
        self._advanced = True
        self.periods += 1

    def handle(self, msg: can.Message) -> None:
        """React to one frame from the bus."""
        if msg.is_error_frame:
            return
        targets = self._targets.get(msg.arbitration_id)
        if not targets:
            return
        data = bytes(msg.data)
        with self.lock:
            if msg.arbitration_id == self._sync_id:
                if not self.lockstep and self._started and not self._advanced:
                    self._advance()           # a period without every command: the last ones held
                self._advanced = False
                self._started = True
                self._commanded.clear()
                self.syncs += 1
                for j in self.joints:
                    j._on_sync()
            for j, fr in targets:
                if not fr.fields:
                    continue
                try:
                    vals = decode(fr, data)
                except ValueError:
                    continue
                j.take_host(fr, vals)
                if "tau_m" in vals:
                    self._commanded.add(j.index)
            if self._started and not self._advanced and len(self._commanded) == self.n:
                self._advance()               # every joint's command for this period is in

    def heartbeat(self) -> None:
        for j in self.joints:
            j.heartbeat()

    def clear_fault(self) -> None:
        """The injected fault is gone on the joints it was raised on."""
        for j in self.joints:
            if j.faults is self.faults:
                j.clear_fault()
