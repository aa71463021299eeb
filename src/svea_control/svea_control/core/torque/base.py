"""Common interface of the inner torque loops.

Each law is written once in continuous-time form -- an output map
``tau_m = output(x, inp)`` and a state derivative ``xdot = derivative(x, inp)`` --
so that the same code serves the discrete controller (``step``, exponential-Euler
integration at the control period, anti-windup, saturation) and the ideal
continuous-rate simulation of Sec. V-A (the simulator integrates ``x`` with the
plant).

The law reads its gains and the actuator through ``_g`` and ``_a``: floats for one
joint, so that the same law code runs on the floats of a scalar chain (``step`` with a
float tau_d) and on arrays (the ideal simulation, the sampled check).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..gravity import GravityModel, NoGravity
from ..params import ActuatorParams, ConfigError, TorqueGains, law_view
from ..signals import JointEstimate, saturate

GAIN_FIELDS = ("L_d", "L_p", "L_i", "P_w", "I_w")
ACTUATOR_FIELDS = ("B", "K_j", "D_j", "tau_m_max")


def _sign(v: float) -> int:
    return (v > 0.0) - (v < 0.0)


@dataclass(slots=True)
class TorqueLoopInput:
    """What a torque loop sees in one cycle: the controller-side joint signals
    and the desired joint torque tau_d (6) with its time derivative."""

    est: JointEstimate
    tau_d: np.ndarray
    tau_d_dot: np.ndarray


class TorqueController(ABC):
    """One inner joint-torque loop for N joints.

    :param actuator: B, K_j, D_j and the motor torque limit.
    :param gains: gains of this law (``gains.law`` must match).
    :param gravity: model for the tau_g feed-forward terms (ignored unless
        ``gains.gravity_ff``).
    """

    law: ClassVar[str]
    state_names: ClassVar[tuple[str, ...]]
    #: states whose integration is frozen while the output saturates (anti-windup)
    integrator_states: ClassVar[tuple[str, ...]]
    #: the integrator state used to absorb a gain change (bumpless transfer)
    bumpless_state: ClassVar[str | None] = None
    requires_viscosity: ClassVar[bool] = False
    #: the optional signals of :class:`~svea_control.core.signals.SignalChain` the law reads
    signals: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, actuator: ActuatorParams, gains: TorqueGains,
                 gravity: GravityModel | None = None) -> None:
        self.actuator = actuator
        self._a = law_view(actuator, ACTUATOR_FIELDS)
        self._check_gains(gains)
        self.gains = gains
        self.gravity: GravityModel = gravity if gravity is not None else NoGravity()
        n = actuator.n
        self._x: np.ndarray | list[float] = np.zeros((len(self.state_names), n))
        self._int_rows = [self.state_names.index(s) for s in self.integrator_states]
        self.tau_m_unsat = np.zeros(n)
        self.saturated = np.zeros(n, dtype=bool)
        self._h_key: tuple | None = None
        self._h = np.zeros_like(self._x)
        self._h_list: list[float] = []

    @property
    def x(self) -> np.ndarray:
        """The law's states, shape (len(state_names), N) (a copy while a scalar chain
        steps the law: assign to it, do not write into it)."""
        x = self._x
        return np.array(x)[:, None] if type(x) is list else x

    @x.setter
    def x(self, value: np.ndarray) -> None:
        self._x = np.array(value, dtype=float)

    @property
    def gains(self) -> TorqueGains:
        return self._gains

    @gains.setter
    def gains(self, gains: TorqueGains) -> None:
        self._gains = gains
        self._g = law_view(gains, GAIN_FIELDS)
        self._lcB = gains.load_comp * self._a.B   # the B qddot compensation gain, once per gain set

    # -- validation -------------------------------------------------------------------
    def _check_gains(self, gains: TorqueGains) -> None:
        if gains.law != self.law:
            raise ConfigError("torque.law", f"gains are for {gains.law!r}, controller is {self.law!r}")
        if gains.n != self.actuator.n:
            raise ConfigError("torque", f"gains have {gains.n} joints, actuator has {self.actuator.n}")
        if self.requires_viscosity:
            zero = np.flatnonzero(self.actuator.D_j <= 0.0)
            if zero.size:
                raise ConfigError(f"actuator.D_j[{int(zero[0])}]",
                                  f"{self.law} needs a viscous joint (D_j > 0); D_j = 0 is an SEA: "
                                  "use sea_tc_df or sea_tc_vs")

    # -- the law, continuous-time form -----------------------------------------------------
    @abstractmethod
    def output(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        """Unsaturated motor torque tau_m for controller state ``x``."""

    @abstractmethod
    def derivative(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        """dx/dt, same shape as ``x``."""

    def decay_rates(self) -> np.ndarray:
        """Self-decay rate a >= 0 of each state (x' = -a x + ...); 0 for integrators.

        ``step`` integrates with exponential Euler so that stiff filter states stay
        exact for a held input."""
        return np.zeros_like(self.x)

    def tau_g_ddot(self, est: JointEstimate) -> np.ndarray:
        """Second time derivative of tau_g, or 0 when the feed-forward is off."""
        if not self.gains.gravity_ff:
            return 0.0 if type(est.q) is float else np.zeros_like(est.q)
        return self.gravity.tau_g_ddot(est.q, est.qdot, est.qddot)

    # -- discrete controller ---------------------------------------------------------------
    def reset(self) -> None:
        """Zero all integrator and filter states."""
        x = self._x
        if type(x) is list:
            self._x = [0.0] * len(x)
        else:
            x[:] = 0.0

    def _rows(self, x: np.ndarray | list[float], *rows: np.ndarray | float) -> np.ndarray | list[float]:
        """The state derivative's rows, in the representation of ``x``."""
        if type(x) is list:
            return list(rows)
        dx = np.empty_like(x)   # row fill: a third of np.stack's cost
        for i, r in enumerate(rows):
            dx[i] = r
        return dx

    def step(self, inp: TorqueLoopInput, dt: float) -> np.ndarray:
        """Compute the saturated motor torque for this cycle and advance the state by ``dt``.

        Anti-windup: an integrator is frozen on the joints whose output saturates
        while its input would push further into saturation (conditional integration).

        A float tau_d (a scalar chain, one joint) steps the law in floats and returns a
        float; the same operations in the same order as on arrays.
        """
        if type(inp.tau_d) is float:
            return self._step_scalar(inp, dt)
        x = self._x
        if type(x) is list:
            x = self._x = np.array(x)[:, None]
        tau_u = self.output(x, inp)
        tau = saturate(tau_u, self.actuator.tau_m_max)
        xdot = self.derivative(x, inp)
        sat = tau != tau_u
        if sat.any():   # (the method: a third of np.any's per-call cost)
            for r in self._int_rows:
                push = sat & (np.sign(xdot[r]) == np.sign(tau_u))
                xdot[r] = np.where(push, 0.0, xdot[r])
        self._x = x + self.step_weights(dt) * xdot
        self.tau_m_unsat = tau_u
        self.saturated = sat
        return tau

    def _step_scalar(self, inp: TorqueLoopInput, dt: float) -> float:
        x = self._x
        if type(x) is not list:
            x = self._x = [float(v) for v in x[:, 0]]
        tau_u = self.output(x, inp)
        lim = self._a.tau_m_max
        tau = min(max(tau_u, -lim), lim)
        xdot = self.derivative(x, inp)
        sat = tau != tau_u
        if sat:
            s_u = _sign(tau_u)
            for r in self._int_rows:
                if _sign(xdot[r]) == s_u:
                    xdot[r] = 0.0
        hk = self._h_key
        if hk is None or hk[0] != dt or hk[1] is not self.gains or hk[2] is not self.actuator:
            self.step_weights(dt)
        h = self._h_list
        self._x = [xi + hi * di for xi, hi, di in zip(x, h, xdot)]
        self.tau_m_unsat = tau_u
        self.saturated = sat
        return tau

    def step_weights(self, dt: float) -> np.ndarray:
        """Exponential-Euler weights h = (1 - exp(-a dt)) / a (dt where a = 0), per state.

        Cached: they change only with the gains (set_gains) or ``dt``."""
        hk = self._h_key  # holds the objects, so identity cannot be reused
        if hk is not None and hk[0] == dt and hk[1] is self.gains and hk[2] is self.actuator:
            return self._h
        a = self.decay_rates()
        with np.errstate(divide="ignore", invalid="ignore"):
            self._h = np.where(a > 0.0, -np.expm1(-a * dt) / np.where(a > 0.0, a, 1.0), dt)
        self._h_key = (dt, self.gains, self.actuator)
        if self._h.shape[1] == 1:
            self._h_list = [float(v) for v in self._h[:, 0]]
        return self._h

    # -- runtime tuning ----------------------------------------------------------------------
    def set_gains(self, gains: TorqueGains, inp: TorqueLoopInput | None = None) -> None:
        """Switch gains at a cycle boundary.

        With ``inp`` (the current cycle's input) the transfer is bumpless: the
        integrator named by ``bumpless_state`` is re-initialised so that the
        unsaturated output is the same before and after the switch (possible on
        joints where that integrator has a non-zero output gain under the new gains).
        """
        self._check_gains(gains)
        if inp is None or self.bumpless_state is None:
            self.gains = gains
            return
        x = self._x
        before = self.output(x, inp)
        self.gains = gains
        after = self.output(x, inp)
        r = self.state_names.index(self.bumpless_state)
        k = self.output_gain(self.bumpless_state)
        if type(x) is list:
            k1 = float(k[0])
            if k1 != 0.0:
                x[r] = x[r] + (before - after) / k1
            return
        ok = k != 0.0
        x[r] = np.where(ok, x[r] + (before - after) / np.where(ok, k, 1.0), x[r])

    def output_gain(self, state: str) -> np.ndarray:
        """d tau_m / d x[state] under the current gains (the output is affine in x)."""
        r = self.state_names.index(state)
        z = np.zeros(self.actuator.n)
        dummy = TorqueLoopInput(JointEstimate(z, z, z, z, z, z, z), z, z)
        x0 = np.zeros((len(self.state_names), self.actuator.n))
        x1 = x0.copy()
        x1[r] = 1.0
        grav, self.gravity = self.gravity, NoGravity()
        try:
            return self.output(x1, dummy) - self.output(x0, dummy)
        finally:
            self.gravity = grav
