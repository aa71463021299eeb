"""Online passivity observer at the link port, and its reaction.

The energy balance of Theorem 1 / (31) at the port (-qdot, tau_j - tau_g), per joint:

    G(t) = int_0^t qdot (tau_j - tau_g) dt + S_vs,    S_vs = 1/2 K_p (q - q_d)^2,

the work the actuator did on the link (tau_j is the joint spring's torque, the port
of Fig. 6; the gravity potential is taken off with tau_g) plus what the desired
impedance (6) stores.  The ideal impedance has dG/dt = -K_d qdot^2 <= 0 while q_d and
K_p are constant.  The work is summed from position increments at the samples,
sum 1/2 (tau_k + tau_k+1)(q_k+1 - q_k), so no velocity estimate (and no filter lag,
which makes a spring look active) enters it.  The observer keeps G over each stretch
of constant q_d and K_p and reports the *excess* G - min G since the stretch began:
energy the actuator created over some interval (``svea-analyze`` reports the largest
excess of a recorded run, offline, with the same class).  An *event* is the excess
crossing the tolerance ``tol_abs + tol_rel * S_vs(stretch start)``; it is re-armed
when the excess falls below half the tolerance or a new stretch begins.

The physical joint spring's energy 1/2 K_j (theta - q)^2 is *not* part of the
storage: the motor is a source, and the work it puts into its own spring (0.5 J at a
20 Nm hold on the Table II joint) would count as created.  The storage that makes the
port passive is the one of the positive-real lemma (proof of Theorem 1), internal to
the controlled actuator and small next to ``tol_abs`` for the shipped gains.

Reactions (``passivity_reaction``): ``warn`` counts and reports; ``damp`` adds a
variable damping -alpha qdot to tau_d that dissipates the excess above the tolerance
within one period, alpha <= ``damp_max`` (a passivity observer / passivity controller
in the manner of Hannaford and Ryu 2002); ``stop`` asks for safe torque off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .gravity import GravityModel, NoGravity
from .params import ConfigError

REACTIONS = ("warn", "damp", "stop")


@dataclass(frozen=True)
class ObserverParams:
    """Tolerances [J] and the reaction; ``damp_max`` [Nm s/rad] bounds the added damping."""

    reaction: str = "warn"
    tol_abs: float = 0.02
    tol_rel: float = 0.005
    damp_max: float = 20.0

    def __post_init__(self) -> None:
        if self.reaction not in REACTIONS:
            raise ConfigError("passivity_reaction", f"expected one of {', '.join(REACTIONS)}, got {self.reaction!r}")
        for name in ("tol_abs", "tol_rel", "damp_max"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ConfigError(name, f"must be finite and >= 0, got {v!r}")


class PassivityObserver:
    """The balance above for N joints, fed once per sample (see the module docstring).

    :param n: number of joints.
    :param dt: sample period [s] (for the damping of the ``damp`` reaction).
    :param gravity: the model whose tau_g is taken off the port torque.

    Fed floats (a scalar chain, one joint) it keeps its balance in floats, with the same
    operations in the same order; ``G``, ``excess``, ``peak`` and ``alpha`` read as
    arrays of shape (N,) either way.
    """

    def __init__(self, n: int, dt: float, params: ObserverParams | None = None,
                 gravity: GravityModel | None = None) -> None:
        self.dt = float(dt)
        self.params = params or ObserverParams()
        self.gravity: GravityModel = gravity if gravity is not None else NoGravity()
        self._gravity_free = isinstance(self.gravity, NoGravity)
        self._G = np.zeros(n)          # [J] balance since the stretch began
        self._excess = np.zeros(n)     # [J] G - min G over the stretch
        self._peak = np.zeros(n)       # [J] largest excess ever (what svea-analyze reports)
        self._alpha = np.zeros(n)      # [Nm s/rad] damping to add this cycle (reaction damp)
        self.events = 0
        self.stop_requested = False
        self._armed: np.ndarray | bool = np.ones(n, dtype=bool)
        self._all_armed = True
        self._prev: tuple | None = None
        self._key: tuple | None = None
        self._S0 = 0.0
        self._tol = self.tolerance()
        self._W = np.zeros(n)
        self._min = np.zeros(n)
        self._scalar = False

    G = property(lambda self: _arr(self._G), doc="[J] the balance since the stretch began, per joint")
    excess = property(lambda self: _arr(self._excess), doc="[J] G - min G over the stretch, per joint")
    peak = property(lambda self: _arr(self._peak), doc="[J] the largest excess so far, per joint")
    alpha = property(lambda self: _arr(self._alpha), doc="[Nm s/rad] the damping the damp reaction adds")

    def _represent(self, scalar: bool) -> None:
        """Switch the state between floats (one joint) and arrays."""
        names = ("_G", "_excess", "_peak", "_alpha", "_W", "_min")
        if scalar:
            if any(np.size(getattr(self, k)) != 1 for k in names):
                raise ValueError("a float sample is for one joint; this observer has more")
            for k in names:
                setattr(self, k, float(np.asarray(getattr(self, k)).reshape(-1)[0]))
            self._armed = bool(np.asarray(self._armed).reshape(-1)[0])
        else:
            for k in names:
                setattr(self, k, _arr(getattr(self, k)))
            self._armed = np.array([self._armed]) if type(self._armed) is bool else self._armed
        self._prev, self._key = None, None
        self._scalar = scalar

    def restart(self) -> None:
        """Start a new stretch at the next sample (after a reset or a restart of the joint)."""
        self._prev, self._key = None, None

    def tolerance(self) -> float:
        return self.params.tol_abs + self.params.tol_rel * self._S0

    def observe(self, q: np.ndarray, qdot: np.ndarray, tau_j: np.ndarray, q_d: np.ndarray,
                K_p: np.ndarray) -> bool:
        """Add one sample; returns True when an event fires at it (``qdot`` is used only
        by the ``damp`` reaction).  All floats (one joint) or all arrays."""
        if type(q) is float:
            return self._observe_scalar(q, qdot, tau_j, q_d, K_p)
        if self._scalar:
            self._represent(False)
        tau = tau_j if self._gravity_free else tau_j - self.gravity.tau_g(q)
        e = q - q_d
        S = 0.5 * K_p * e * e
        key = (q_d.tobytes(), K_p.tobytes())
        if self._prev is None or key != self._key:
            # a new stretch: the storage changed by definition, so the balance starts over
            self._key, self._S0 = key, float(np.sum(S))
            self._W = np.zeros_like(self._G)
            self._G = S
            self._min = S.copy()
            self._armed[:] = True
            self._all_armed = True
        else:
            q0, tau0 = self._prev
            self._W += 0.5 * (tau + tau0) * (q - q0)
            self._G = self._W + S
            np.minimum(self._min, self._G, out=self._min)
        self._prev = (q, tau)
        self._excess = self._G - self._min
        np.maximum(self._peak, self._excess, out=self._peak)
        tol = self.params.tol_abs + self.params.tol_rel * self._S0
        over = self._excess > tol
        fired = False
        if self._all_armed and not over.any():
            pass   # the common case: nothing to re-arm, nothing fires
        else:
            fire = self._armed & over
            self._armed = np.where(fire, False, self._armed | (self._excess < 0.5 * tol))
            self._all_armed = bool(self._armed.all())
            fired = bool(fire.any())
            if fired:
                self.events += int(fire.sum())
                if self.params.reaction == "stop":
                    self.stop_requested = True
        if self.params.reaction == "damp":
            over_J = np.maximum(self._excess - tol, 0.0)
            v2 = qdot * qdot * self.dt
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                a = np.where((over_J > 0.0) & (v2 > 0.0), over_J / np.where(v2 > 0.0, v2, 1.0), 0.0)
            self._alpha = np.minimum(a, self.params.damp_max)
        return fired

    def _observe_scalar(self, q: float, qdot: float, tau_j: float, q_d: float, K_p: float) -> bool:
        """:meth:`observe` of one joint in floats (numpy's minimum and maximum propagate
        NaN: so do :func:`_fmin` and :func:`_fmax`)."""
        if not self._scalar:
            self._represent(True)
        tau = tau_j if self._gravity_free else tau_j - self.gravity.tau_g(q)
        e = q - q_d
        S = 0.5 * K_p * e * e
        key = (q_d, K_p)
        if self._prev is None or key != self._key:
            self._key, self._S0 = key, S
            self._W = 0.0
            self._G = S
            self._min = S
            self._armed = True
            self._all_armed = True
        else:
            q0, tau0 = self._prev
            self._W += 0.5 * (tau + tau0) * (q - q0)
            self._G = self._W + S
            self._min = _fmin(self._min, self._G)
        self._prev = (q, tau)
        excess = self._excess = self._G - self._min
        self._peak = _fmax(self._peak, excess)
        tol = self.params.tol_abs + self.params.tol_rel * self._S0
        over = excess > tol
        fired = False
        if not (self._all_armed and not over):
            fired = self._armed and over
            self._armed = False if fired else (self._armed or excess < 0.5 * tol)
            self._all_armed = self._armed
            if fired:
                self.events += 1
                if self.params.reaction == "stop":
                    self.stop_requested = True
        if self.params.reaction == "damp":
            over_J = _fmax(excess - tol, 0.0)
            v2 = qdot * qdot * self.dt
            a = over_J / v2 if (over_J > 0.0 and v2 > 0.0) else 0.0
            self._alpha = _fmin(a, self.params.damp_max)
        return fired

    def damping(self, qdot: np.ndarray, qddot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(-alpha qdot, -alpha qddot): what the ``damp`` reaction adds to tau_d and tau_d'."""
        return -self._alpha * qdot, -self._alpha * qddot

    @property
    def energy_generated_J(self) -> float:
        """The largest excess so far, summed over joints [J]."""
        return float(np.sum(self._peak))


def _arr(v: np.ndarray | float) -> np.ndarray:
    return np.array([v]) if type(v) is float else v


def _fmin(a: float, b: float) -> float:
    """np.minimum of two floats (NaN if either is)."""
    return a if (a <= b or a != a) else b


def _fmax(a: float, b: float) -> float:
    """np.maximum of two floats (NaN if either is)."""
    return a if (a >= b or a != a) else b
