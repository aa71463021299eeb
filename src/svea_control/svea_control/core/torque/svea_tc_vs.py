"""SvEA torque control via the motor's velocity servo: (43)-(44), Remark 4."""

from __future__ import annotations

import numpy as np

from .base import TorqueController, TorqueLoopInput


class SveaTcVs(TorqueController):
    """Velocity PI servo (43):  tau_m = P_w (thetadot_d - thetadot) + I_w (theta_d - theta)
    with the desired velocity (44):
        thetadot_d = thetadot + B L_p e_tau + s (P_w s + I_w)^-1 v,
        v = B qddot + tau_j + (D_j s + K_j)^-1 B tau_g''.

    The filter is written s/(P_w s + I_w): that is what makes the closed loop
    equal (45), i.e. SvEA TC-DF with L_p' = L_p P_w and L_i' = L_p I_w (the
    printed (44) reads (I_w s + P_w)^-1 s, which does not reproduce (45)).
    States: ``phi`` = theta_d - theta (servo integrator), ``z`` with
    P_w z' + I_w z = v (so the filter output is z'), ``g`` the gravity filter.
    """

    law = "svea_tc_vs"
    state_names = ("phi", "z", "g")
    integrator_states = ("phi",)
    bumpless_state = "phi"
    signals = frozenset({"thetadot"})
    requires_viscosity = True

    def _terms(self, x: np.ndarray, inp: TorqueLoopInput) -> tuple[np.ndarray, np.ndarray]:
        g, a, est = self._g, self._a, inp.est
        e = inp.tau_d - est.tau_j
        v = self._lcB * est.qddot + est.tau_j + x[2]   # _lcB = load_comp * B
        w = (v - g.I_w * x[1]) / g.P_w
        thetadot_d = est.thetadot + a.B * g.L_p * e + w
        return thetadot_d - est.thetadot, w

    def output(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        e_w, _ = self._terms(x, inp)
        return self._g.P_w * e_w + self._g.I_w * x[0]

    def derivative(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        a, est = self._a, inp.est
        e_w, w = self._terms(x, inp)
        return self._rows(x, e_w, w, (a.B * self.tau_g_ddot(est) - a.K_j * x[2]) / a.D_j)

    def decay_rates(self) -> np.ndarray:
        a, g = self.actuator, self.gains
        return np.stack([np.zeros(a.n), g.I_w / g.P_w, a.K_j / a.D_j])
