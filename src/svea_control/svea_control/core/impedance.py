"""Link-side impedance law (6): PD plus gravity compensation."""

from __future__ import annotations

import numpy as np

from .gravity import GravityModel, NoGravity
from .params import ImpedanceGains, as_gain


class ImpedanceController:
    """tau_d = K_p (q_d - q) - K_d qdot + tau_g(q)   (6).

    Also returns d(tau_d)/dt = -K_p qdot - K_d qddot + d(tau_g)/dt for q_d piecewise
    constant; this is the term whose K_d*qddot part the SEA TC-DF amplifies by L_d (36).

    For one joint the gains are held as floats, so that the law takes and returns
    floats (a scalar chain) as well as arrays.
    """

    def __init__(self, gains: ImpedanceGains, gravity: GravityModel | None = None) -> None:
        self.gains = gains
        self.gravity: GravityModel = gravity if gravity is not None else NoGravity()

    @property
    def gains(self) -> ImpedanceGains:
        return self._gains

    @gains.setter
    def gains(self, gains: ImpedanceGains) -> None:
        self._gains = gains
        self._K_p, self._K_d = as_gain(gains.K_p), as_gain(gains.K_d)
        self._neg_K_p = -self._K_p   # (-K_p) qdot is what -K_p * qdot evaluates, once per gain set

    @property
    def K_p(self) -> np.ndarray | float:
        """K_p as the law evaluates it: a float for one joint, else the array."""
        return self._K_p

    def set_gains(self, gains: ImpedanceGains) -> None:
        """Swap gains at a cycle boundary (the law is static: no state to carry)."""
        if gains.n != self.gains.n:
            raise ValueError(f"gain vector length {gains.n} != joint count {self.gains.n}")
        self.gains = gains

    def tau_pd(self, q: np.ndarray, qdot: np.ndarray, q_d: np.ndarray) -> np.ndarray:
        """The PD part tau_pd of (6)."""
        return self._K_p * (q_d - q) - self._K_d * qdot

    def tau_d(self, q: np.ndarray, qdot: np.ndarray, q_d: np.ndarray) -> np.ndarray:
        """Desired joint torque (6)."""
        return self.tau_pd(q, qdot, q_d) + self.gravity.tau_g(q)

    def tau_d_dot(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        """Time derivative of (6) with q_d held constant."""
        return self._neg_K_p * qdot - self._K_d * qddot + self.gravity.tau_g_dot(q, qdot)
