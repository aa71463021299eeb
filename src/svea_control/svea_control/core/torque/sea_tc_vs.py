"""SEA torque control via the motor's velocity servo, (37)-(38): the known
non-passive baseline (Sec. IV-A, footnote 5, [29])."""

from __future__ import annotations

import numpy as np

from .base import TorqueController, TorqueLoopInput


class SeaTcVs(TorqueController):
    """tau_m = P_w (thetadot_d - thetadot) + I_w (theta_d - theta)   (37)
    thetadot_d = L_p e_tau + L_i int(e_tau)                          (38)

    thetadot implicitly feeds back tau_j' (thetadot = K_j^-1 tau_j' + qdot), so no
    D-term is needed for a stable torque loop; but the link-side port is not
    passive (the paper argues by relative degree, footnote 5; the exact check in
    passivity.py finds Re G(jw) < 0 in a frequency band for every gain set tried).  With
    ``gravity_ff`` the B K_j^-1 tau_g'' term of Remark 3 is added.
    States: ``xi`` = int(e_tau), ``phi`` = theta_d - theta.
    """

    law = "sea_tc_vs"
    state_names = ("xi", "phi")
    integrator_states = ("xi", "phi")
    bumpless_state = "phi"
    signals = frozenset({"thetadot"})

    def _e_w(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        g, est = self._g, inp.est
        e = inp.tau_d - est.tau_j
        return g.L_p * e + g.L_i * x[0] - est.thetadot

    def output(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        g, a = self._g, self._a
        ff = a.B / a.K_j * self.tau_g_ddot(inp.est)
        return g.P_w * self._e_w(x, inp) + g.I_w * x[1] + ff

    def derivative(self, x: np.ndarray, inp: TorqueLoopInput) -> np.ndarray:
        return self._rows(x, inp.tau_d - inp.est.tau_j, self._e_w(x, inp))
