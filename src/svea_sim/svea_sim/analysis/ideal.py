"""The ideal impedance: the link under law (6) with perfect torque tracking
(tau_j = tau_d), driven by the recorded q_d and tau_ext, against the same
environment:  M qddot = tau_d(q, qdot, q_d) + tau_ext + tau_env(q, qdot) - D_l qdot."""

from __future__ import annotations

import numpy as np

from svea_control.core import make_gravity
from svea_control.core.impedance import ImpedanceController
from svea_control.core.params import ImpedanceGains

from ..plant import PlantParams


def ideal_impedance_response(t: np.ndarray, q0: np.ndarray, qdot0: np.ndarray, q_d: np.ndarray,
                             tau_ext: np.ndarray, gains: ImpedanceGains, plant: PlantParams,
                             gravity_cfg: dict | None = None, substeps: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """q, qdot of the ideal closed loop at the rows of ``t`` (q_d, tau_ext held over
    each row's period; RK4 with ``substeps`` per period).  Gravity, when modelled,
    is compensated exactly by (6) and so cancels."""
    law = ImpedanceController(gains, make_gravity(gravity_cfg) if gravity_cfg else None)
    env, M, D_l = plant.environment, plant.M, plant.D_l
    K = t.size
    q, qd = np.empty((K, q0.size)), np.empty((K, q0.size))
    x = np.array([q0, qdot0], dtype=float)

    def f(x: np.ndarray, qdes: np.ndarray, te: np.ndarray) -> np.ndarray:
        # tau_j = tau_d = tau_pd + tau_g, and the link feels -tau_g: the PD part remains
        tau = law.tau_pd(x[0], x[1], qdes) + te + env.torque(x[0], x[1]) - D_l * x[1]
        return np.array([x[1], tau / M])

    for i in range(K):
        q[i], qd[i] = x
        if i + 1 == K:
            break
        h = (t[i + 1] - t[i]) / substeps
        for _ in range(substeps):
            k1 = f(x, q_d[i], tau_ext[i])
            k2 = f(x + 0.5 * h * k1, q_d[i], tau_ext[i])
            k3 = f(x + 0.5 * h * k2, q_d[i], tau_ext[i])
            k4 = f(x + h * k3, q_d[i], tau_ext[i])
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return q, qd
