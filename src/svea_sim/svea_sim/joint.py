"""The simulated FJR plant (3)-(5) behind the cycle's joint interface.

``read()`` gives the state of cycle k as the joint's sensors would (encoder and
torque-sensor resolution; velocities exact), ``write(tau_m)`` holds tau_m
(clamped to the motor limit) over one period, integrates it with RK4 sub-steps
and moves to k + 1.  With the plant's bench model on (:mod:`svea_sim.bench_model`) the
reading has its sensor noise, offset, dynamics and delay, and tau_m reaches the motor
through its delay and current-loop lag.  Used by the offline simulator and the plant
node alike.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from svea_control.core.signals import quantize_float
from svea_control.runtime.clock import CycleClock
from svea_control.runtime.joint import JointReading

from .bench_model import Actuation, Measurement
from .plant import FJRPlant

TauExtFn = Callable[[int], np.ndarray]


class SimulatedJoint:
    """:class:`~svea_control.runtime.joint.JointInterface` of a simulated plant.

    The state lives in floats, one ``(q, qdot, theta, thetadot)`` per joint, integrated by
    the plant's :meth:`~svea_sim.plant.FJRPlant.step` kernels; :attr:`x` and
    :attr:`x_prev` give it as a (4, N) array.

    :param tau_ext: external torque in force at a stamp [ns] (None: none);
    :param substeps: RK4 steps per period (None: from the plant's fastest time scale);
    :param duration_ns: :attr:`finished` once cycle k is this long after the start (0: never);
    :param clock: the stamps of the cycles (None: from 0, as the offline simulator's).
    """

    def __init__(self, plant: FJRPlant, rate_hz: float, q0: np.ndarray, *, substeps: int | None = None,
                 encoder_resolution: float = 0.0, tau_j_resolution: float = 0.0,
                 tau_ext: TauExtFn | None = None, duration_ns: int = 0, clock: CycleClock | None = None) -> None:
        self.plant = plant
        self.n = plant.n
        self.rate_hz = float(rate_hz)
        self.clock = clock if clock is not None else CycleClock(rate_hz)
        self.T = 1.0 / self.rate_hz
        self.substeps = int(substeps) if substeps else plant.substeps_for(self.T)
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {self.substeps}")
        self.h = self.T / self.substeps
        self.enc_res, self.tj_res = float(encoder_resolution), float(tau_j_resolution)
        zero = np.zeros(self.n)
        zero.flags.writeable = False
        self.tau_ext_fn: TauExtFn = tau_ext if tau_ext is not None else (lambda ns: zero)
        self.duration_ns = int(duration_ns)
        self._s: list[tuple[float, float, float, float]] = [tuple(c) for c in plant.rest_state(q0).T.tolist()]
        self._s_prev = self._s         # the state before the last write
        self._lim = plant.actuator.tau_m_max.tolist()
        self._kd = list(zip(plant.actuator.K_j.tolist(), plant.actuator.D_j.tolist()))
        self._tj = self._joint_torques(self._s)
        bench = plant.bench
        #: the bench model's sensors and motor side (:mod:`svea_sim.bench_model`), None when off
        self.measurement = Measurement(bench, self.T, self._rows()) if bench is not None and bench.measures else None
        self.actuation = Actuation(bench, self.T, self.h) if bench is not None and bench.actuates else None
        self.k = 0
        self.tau_m = zero              # applied over the period that ended at cycle k
        self.tau_ext = zero            # in force over the last written period
        self.finished = False
        self.dropped = 0               # ticks skipped without being integrated (see skip)

    def _joint_torques(self, s: list[tuple[float, float, float, float]]) -> list[float]:
        """tau_j (5) per joint."""
        return [kj * (th - q) + dj * (thd - qd) for (q, qd, th, thd), (kj, dj) in zip(s, self._kd)]

    def _rows(self) -> list[list[float]]:
        """The true (q, qdot, tau_j, theta, thetadot) of cycle k, one list per signal."""
        s = self._s
        return [[c[0] for c in s], [c[1] for c in s], list(self._tj), [c[2] for c in s], [c[3] for c in s]]

    @property
    def x(self) -> np.ndarray:
        """The plant state of cycle k, shape (4, N) (a new array)."""
        return np.array(self._s).T

    @property
    def x_prev(self) -> np.ndarray:
        """The state before the last write, shape (4, N)."""
        return np.array(self._s_prev).T

    def stamp(self, k: int | None = None) -> int:
        return self.clock.stamp(self.k if k is None else k)

    def skip(self, m: int) -> None:
        """``m`` ticks passed without a cycle (a realtime host that woke late): the cycle
        counter moves on, so that the stamps stay on the clock's grid, and the plant is not
        integrated over them (:attr:`dropped`): a simulated joint that cannot keep up loses
        that time rather than fall further behind (integrating them costs what made it late)."""
        if m > 0:
            self.k += m
            self.dropped += m
            if self.duration_ns and self.clock.elapsed_ns(self.k) >= self.duration_ns:
                self.finished = True

    def prepare(self, t_tick: float | None, fallback: Callable[[], np.ndarray | None]) -> None:
        """Nothing to prepare: the simulated joint applies what the cycle writes."""

    def read(self) -> JointReading:
        """The state of cycle k as the sensors give it: q, theta and tau_j quantised
        (:func:`~svea_control.core.signals.quantize_float`), the velocities exact."""
        er, tr = self.enc_res, self.tj_res
        if self.measurement is not None:
            q, qd, tj, th, thd = self.measurement.current
            rows = [[quantize_float(v, er) for v in q], qd, [quantize_float(t, tr) for t in tj],
                    [quantize_float(v, er) for v in th], thd]
        else:
            rows = [[quantize_float(s[0], er) for s in self._s], [s[1] for s in self._s],
                    [quantize_float(t, tr) for t in self._tj], [quantize_float(s[2], er) for s in self._s],
                    [s[3] for s in self._s]]
        a = np.array(rows)
        return JointReading(self.k, self.stamp(), a[0], a[1], a[2], a[3], a[4], self.tau_m)

    def write(self, tau_m: np.ndarray) -> None:
        """Hold ``tau_m``, clamped to +-tau_m_max, over one period (RK4 sub-steps) and
        move to cycle k + 1."""
        tm = [min(max(u, -lim), lim) for u, lim in zip(tau_m.tolist(), self._lim)]
        self.tau_m = np.array(tm)
        self.tau_ext = ext = self.tau_ext_fn(self.stamp())
        h, m = self.h, self.substeps
        self._s_prev = s = self._s
        act = self.actuation
        if act is None:
            self._s = self.plant.advance(s, tm, ext.tolist(), h, m)
        else:
            cmd, du = act.command(tm)
            self._s = self.plant.advance(s, cmd, ext.tolist(), h, m, du, act.e_half)
            act.advance(cmd, du)
        self._tj = self._joint_torques(self._s)
        if self.measurement is not None:
            self.measurement.update(self._rows())
        self.k += 1
        if self.duration_ns and self.clock.elapsed_ns(self.k) >= self.duration_ns:
            self.finished = True
