"""SEA torque control via direct feedback: (10) with the PID (12)."""

from __future__ import annotations

import numpy as np

from .base import TorqueController, TorqueLoopInput


class SeaTcDf(TorqueController):
    """tau_m = tau_j + B qddot + B K_j^-1 tau_g'' + B u                       (10)
    u = L_d e_tau' + L_p e_tau + L_i int(e_tau),  e_tau = tau_d - tau_j          (12)

    Closed torque loop (13); passive with the impedance law when (25)-(27) hold.
    The D-term carries -K_d qddot through tau_d' (36): the acceleration
    amplification the paper warns about.  L_i = 0 is the PD variant (Remark 2).
    State: ``xi`` = int(e_tau).
    """

    law = "sea_tc_df"
    state_names = ("xi",)
    integrator_states = ("xi",)
    bumpless_state = "xi"
    signals = frozenset({"tau_j_dot"})

    def output(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        g, a, est = self._g, self._a, inp.est
        e = inp.tau_d - est.tau_j
        e_dot = inp.tau_d_dot - est.tau_j_dot
        u = g.L_d * e_dot + g.L_p * e + g.L_i * x[0]
        return est.tau_j + self._lcB * est.qddot + a.B / a.K_j * self.tau_g_ddot(est) + a.B * u

    def derivative(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        return self._rows(x, inp.tau_d - inp.est.tau_j)
