"""The ideal impedance: the link under law (6) with perfect torque tracking
(tau_j = tau_d), driven by the recorded q_d and tau_ext, against the same
environment:  M qddot = tau_d(q, qdot, q_d) + tau_ext + tau_env(q, qdot) - D_l qdot.

Gravity, when modelled, is compensated exactly by (6) and cancels, so for decoupled
joints the loop is linear in each contact regime (free, or in contact with the end-stop
spring and damper): each row is advanced with the exact zero-order-hold discretisation
of the regime the row starts in (q_d, tau_ext held over the row).  A contact that begins
or ends inside a row is taken at the next row (3 kHz: 0.33 ms).

Coupled links (``plant.link_dynamics: urdf``) are not linear: M(q) qddot + C(q, qdot) qdot
= tau_d + tau_ext + tau_env - D_l qdot, integrated with RK4 (four steps a row, the
links' model without gravity, which (6) cancels)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from svea_control.core.impedance import ImpedanceController
from svea_control.core.params import ImpedanceGains

from ..plant import PlantParams


def _zoh(M: float, k: float, d: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Phi, Gamma of x' = [[0, 1], [-k/M, -d/M]] x + [0, 1/M] u over dt (exact)."""
    F = np.zeros((3, 3))
    F[0, 1] = 1.0
    F[1, 0], F[1, 1], F[1, 2] = -k / M, -d / M, 1.0 / M
    E = expm(F * dt)
    return E[:2, :2], E[:2, 2]


def ideal_impedance_response(t: np.ndarray, q0: np.ndarray, qdot0: np.ndarray, q_d: np.ndarray,
                             tau_ext: np.ndarray, gains: ImpedanceGains, plant: PlantParams,
                             gravity_cfg: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """q, qdot of the ideal closed loop at the rows of ``t`` (uniformly spaced)."""
    law = ImpedanceController(gains)  # the PD part of (6); tau_g cancels against gravity
    if plant.links is not None:
        return _coupled_response(t, q0, qdot0, q_d, tau_ext, law, plant)
    env = plant.environment
    n, K = q0.size, t.size
    dt = float(np.median(np.diff(t))) if K > 1 else 0.0
    # stiffness and damping of law (6) in the state equation, via the law itself
    one = np.ones(n)
    Kp = law.tau_pd(-one, np.zeros(n), np.zeros(n))   # K_p (q_d - q) at q = -1, q_d = 0
    Kd = -law.tau_pd(np.zeros(n), one, np.zeros(n))   # -(-K_d qdot) at qdot = 1
    M, D_l = plant.M, plant.D_l
    regimes = []
    for contact in (False, True):
        phis, gams = [], []
        for j in range(n):
            k = Kp[j] + (env.stiffness[j] if contact else 0.0)
            d = Kd[j] + D_l[j] + (env.damping[j] if contact else 0.0)
            P, G = _zoh(float(M[j]), float(k), float(d), dt)
            phis.append(P)
            gams.append(G)
        regimes.append((np.array(phis), np.array(gams)))  # (n, 2, 2), (n, 2)
    q, qd = np.empty((K, n)), np.empty((K, n))
    x0, x1 = np.array(q0, dtype=float), np.array(qdot0, dtype=float)
    pos = env.position
    for i in range(K):
        q[i], qd[i] = x0, x1
        if i + 1 == K:
            break
        contact = env.bilateral or bool(np.any(env.in_contact(x0) & (env.stiffness > 0)))
        (P, G) = regimes[1 if contact else 0]
        c = env.in_contact(x0) | env.bilateral if contact else np.zeros(n, dtype=bool)
        # input u = K_p q_d + tau_ext (+ k * position for a joint in contact)
        u = Kp * q_d[i] + tau_ext[i] + np.where(c, env.stiffness * pos, 0.0)
        if contact and not np.all(c):  # joints not in contact use the free regime
            Pf, Gf = regimes[0]
            P = np.where(c[:, None, None], P, Pf)
            G = np.where(c[:, None], G, Gf)
        x0, x1 = P[:, 0, 0] * x0 + P[:, 0, 1] * x1 + G[:, 0] * u, P[:, 1, 0] * x0 + P[:, 1, 1] * x1 + G[:, 1] * u
    return q, qd


def _coupled_response(t: np.ndarray, q0: np.ndarray, qdot0: np.ndarray, q_d: np.ndarray, tau_ext: np.ndarray,
                      law: ImpedanceController, plant: PlantParams, steps: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The ideal impedance on coupled links: RK4 on (q, qdot) of the rigid-body model."""
    from svea_control.core.rigid_body import rigid_body_model
    links = plant.links
    assert links is not None
    free = rigid_body_model(links.urdf, links.joint_names, 0.0)   # tau_g is cancelled by (6)
    env, D_l = plant.environment, plant.D_l
    K, n = t.size, q0.size
    dt = float(np.median(np.diff(t))) if K > 1 else 0.0
    q, qd = np.empty((K, n)), np.empty((K, n))
    x, v = np.array(q0, dtype=float), np.array(qdot0, dtype=float)

    def acc(x: np.ndarray, v: np.ndarray, qdi: np.ndarray, te: np.ndarray) -> np.ndarray:
        return free.forward_dynamics(x, v, law.tau_pd(x, v, qdi) + te + env.torque(x, v) - D_l * v)

    h = dt / steps
    for i in range(K):
        q[i], qd[i] = x, v
        if i + 1 == K:
            break
        qdi, te = q_d[i], np.where(np.isfinite(tau_ext[i]), tau_ext[i], 0.0)   # a row without tau_ext: none
        for _ in range(steps):
            a1 = acc(x, v, qdi, te)
            a2 = acc(x + 0.5 * h * v, v + 0.5 * h * a1, qdi, te)
            a3 = acc(x + 0.5 * h * (v + 0.5 * h * a1), v + 0.5 * h * a2, qdi, te)
            a4 = acc(x + h * (v + 0.5 * h * a2), v + h * a3, qdi, te)
            x, v = (x + h * v + h * h / 6.0 * (a1 + a2 + a3),
                    v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4))
    return q, qd
