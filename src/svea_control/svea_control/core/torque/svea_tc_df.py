"""SvEA torque control via direct feedback: (16) with the PI (18)."""

from __future__ import annotations

import numpy as np

from .base import TorqueController, TorqueLoopInput


class SveaTcDf(TorqueController):
    """tau_m = tau_j + B qddot + (D_j s + K_j)^-1 B tau_g'' + B u            (16)
    u = L_p e_tau + L_i int(e_tau)                                              (18)

    Closed torque loop (19); passive with the impedance law when (39) holds.  No
    D-term: qddot enters only through the B qddot cancellation, never multiplied
    by a control gain.  States: ``xi`` = int(e_tau), ``g`` = the first-order filter
    (D_j s + K_j)^-1 B tau_g''.
    """

    law = "svea_tc_df"
    state_names = ("xi", "g")
    integrator_states = ("xi",)
    bumpless_state = "xi"
    requires_viscosity = True

    def output(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        g, a, est = self._g, self._a, inp.est
        e = inp.tau_d - est.tau_j
        u = g.L_p * e + g.L_i * x[0]
        return est.tau_j + self._lcB * est.qddot + x[1] + a.B * u   # _lcB = load_comp * B

    def derivative(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        a, est = self._a, inp.est
        e = inp.tau_d - est.tau_j
        return self._rows(x, e, (a.B * self.tau_g_ddot(est) - a.K_j * x[1]) / a.D_j)

    def decay_rates(self) -> np.ndarray:
        a = self.actuator
        return np.stack([np.zeros(a.n), a.K_j / a.D_j])
