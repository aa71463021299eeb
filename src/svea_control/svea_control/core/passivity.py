"""Passivity/stability verdicts for the cascade impedance law (6) + inner torque loop.

Two independent verdicts:

* :func:`sufficient_condition` evaluates the paper's gain conditions, (25)-(27) for
  SEA TC-DF (Theorem 2, L_i = 0 for the PD of Remark 2) and (39) for SvEA TC-DF
  (Theorem 3; for SvEA TC-VS with the effective gains of (45)).  They are
  sufficient only.
* :func:`exact_check` tests what they bound: the closed torque loop (13)/(19)/(45)
  is Hurwitz, and the transfer function from -qdot to tau_j - tau_g ((31) and its
  SvEA counterpart) is positive real, decided exactly from the sign of the
  polynomial Re G(jw) |den|^2 in w^2 and reported on a frequency grid.

Both are computed gravity-free, which Remark 3 / Fig. 6 make sufficient, and per
joint (diagonal gains); a multi-joint verdict holds when it holds on every joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import polynomial as P

from .params import ActuatorParams, ImpedanceGains, TorqueGains
from .tf import S, Rational

DEFAULT_OMEGA = np.logspace(-3, 5, 2001)
"""Frequency grid [rad/s] on which Re G(jw) is reported."""


@dataclass(frozen=True)
class ConditionReport:
    """Verdict of the sufficient conditions.

    ``values`` maps each condition, e.g. ``"(39)"``, to its left-hand side per
    joint; ``margins`` to the same value relative to its positive term (so the
    condition holds iff the margin is > 0, and 1 is the most one can have).
    ``margin`` is the smallest of these, ``worst`` names where it occurs.
    """

    law: str
    satisfied: bool
    margin: float
    worst: str
    values: dict[str, list[float]]
    margins: dict[str, list[float]]
    note: str = ""

    def reason(self) -> str:
        """One line a human can act on."""
        if not self.values:
            return f"{self.law}: {self.note}"
        state = "holds" if self.satisfied else "violated"
        return f"passivity condition {self.worst} {state} (relative margin {self.margin:+.4f})"


def _effective_df(law: str, tg: TorqueGains) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(L_d, L_p, L_i) of the equivalent TC-DF loop; (45) for SvEA TC-VS."""
    if law == "svea_tc_vs":
        return np.zeros_like(tg.L_p), tg.L_p * tg.P_w, tg.L_p * tg.I_w
    return tg.L_d, tg.L_p, tg.L_i


def sufficient_condition(actuator: ActuatorParams, impedance: ImpedanceGains,
                         torque: TorqueGains) -> ConditionReport:
    """Evaluate (25)-(27) or (39) for the configured law."""
    law = torque.law
    K_j, D_j = actuator.K_j, actuator.D_j
    K_p, K_d = impedance.K_p, impedance.K_d
    L_d, L_p, L_i = _effective_df(law, torque)
    conds: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if law == "sea_tc_df" and np.any(D_j > 0.0):
        j = int(np.flatnonzero(D_j > 0.0)[0])
        return ConditionReport(law, False, -math.inf, "none", {}, {},
                               note=f"(25)-(27) are derived for D_j = 0, and joint {j} has D_j = {float(D_j[j]):g}: "
                                    "use svea_tc_df with (39), or judge the loop by exact_check")
    if law == "sea_tc_df":
        pos25 = K_j * L_d * L_p
        conds["(25)"] = (pos25 - L_i, pos25)
        pos26 = K_j * K_d * L_d**2
        conds["(26)"] = (pos26 - (K_d * L_p + K_p * L_d), pos26)
        pos27 = K_j * K_d * L_p**2 + K_p * L_i
        conds["(27)"] = (pos27 - 2.0 * K_j * K_d * L_d * L_i, pos27)
    elif law in ("svea_tc_df", "svea_tc_vs"):
        pos39 = D_j**2 * K_d * L_p**2
        conds["(39)"] = (pos39 - (D_j * K_p + K_j * K_d) * L_p - D_j * K_d * L_i, pos39)
    else:
        return ConditionReport(law, False, -math.inf, "none", {}, {},
                               note="no gain condition exists: SEA TC-VS does not make the link-side "
                                    "port passive (Sec. IV-A, footnote 5, [29])")
    values = {k: v.tolist() for k, (v, _) in conds.items()}
    margins: dict[str, list[float]] = {}
    worst, m_min = "", math.inf
    for k, (v, pos) in conds.items():
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(pos > 0.0, v / np.where(pos > 0.0, pos, 1.0), -math.inf)
        margins[k] = rel.tolist()
        j = int(np.argmin(rel))
        if rel[j] < m_min:
            m_min, worst = float(rel[j]), (k if rel.size == 1 else f"{k} joint {j}")
    note = ""
    if torque.load_comp < 1.0:
        note = "conditions assume full B*qddot compensation; load_comp < 1 is covered by exact_check only"
    return ConditionReport(law, bool(m_min > 0.0), m_min, worst, values, margins, note)


# -- transfer functions -----------------------------------------------------------------

def _loop_terms(actuator: ActuatorParams, torque: TorqueGains, j: int) -> tuple[Rational, Rational, Rational]:
    """(P, Q, R) with tau_j P(s) = Q(s) tau_d + R(s) q for joint j (gravity-free).

    From (4)-(5): B s^2 theta = tau_m - tau_j, theta = tau_j / (D_j s + K_j) + q.
    """
    B, K_j, D_j = (float(v[j]) for v in (actuator.B, actuator.K_j, actuator.D_j))
    Z = Rational.poly(K_j, D_j)
    inv_s = Rational(np.ones(1), np.array([0.0, 1.0]))
    law, tg = torque.law, torque
    if law == "sea_tc_vs":
        Sw = float(tg.P_w[j]) + float(tg.I_w[j]) * inv_s
        Ct = float(tg.L_p[j]) + float(tg.L_i[j]) * inv_s
        motor = B * S * S + Sw * S
        return motor / Z + 1.0 + Sw * Ct, Sw * Ct, -motor
    L_d, L_p, L_i = (float(v[j]) for v in _effective_df(law, tg))
    C = L_d * S + L_p + L_i * inv_s
    return S * S / Z + C, C, (tg.load_comp - 1.0) * S * S


def torque_loop_tf(actuator: ActuatorParams, torque: TorqueGains, j: int = 0) -> Rational:
    """T(s) = (tau_j - tau_g)/tau_pd with the link clamped: (13), (19) or (45)."""
    P_, Q, _ = _loop_terms(actuator, torque, j)
    return Q / P_


def port_tf(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
            j: int = 0) -> Rational:
    """G(s) = (tau_j - tau_g)/(-qdot) with tau_d from (6): (31) and its SvEA form."""
    P_, Q, R = _loop_terms(actuator, torque, j)
    pd = Rational.poly(float(impedance.K_p[j]), float(impedance.K_d[j]))
    return (pd * Q - R) / (S * P_)


def _re_poly(G: Rational) -> np.ndarray:
    """Coefficients (ascending in x = w^2) of Re[N(jw) D(-jw)], same sign as Re G(jw)."""
    d_neg = G.den * (-1.0) ** np.arange(G.den.size)
    h = P.polymul(G.num, d_neg)
    even = h[0::2]
    return even * (-1.0) ** np.arange(even.size)


def _nonneg_on_positive_axis(c: np.ndarray) -> bool:
    """Exact test that the polynomial sum c_m x^m is >= 0 for all x > 0."""
    c = np.trim_zeros(np.asarray(c, dtype=float), "b")
    if c.size == 0:
        return True
    roots = P.polyroots(c) if c.size > 1 else np.zeros(0)
    real_pos = sorted(r.real for r in roots if abs(r.imag) <= 1e-9 * max(1.0, abs(r)) and r.real > 0.0)
    pts = [1.0] if not real_pos else (
        [real_pos[0] / 2.0] + [0.5 * (a + b) for a, b in zip(real_pos, real_pos[1:])] + [real_pos[-1] * 2.0])
    for x in pts:
        terms = c * x ** np.arange(c.size)
        if terms.sum() < -1e-10 * np.abs(terms).sum():
            return False
    return True


@dataclass(frozen=True)
class ExactReport:
    """Exact verdict per joint.

    ``torque_poles_max_real``: largest real part of the closed torque-loop poles
    (< 0: Hurwitz).  ``pr_index``: min over the frequency grid of
    Re G(jw)/|G(jw)| = cos(phase), >= 0 where G is positive real on the grid.
    """

    hurwitz: bool
    positive_real: bool
    torque_poles_max_real: list[float]
    pr_index: list[float]
    relative_degree: list[int]
    per_joint_pr: list[bool] = field(default_factory=list)


def exact_check(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
                omega: np.ndarray = DEFAULT_OMEGA) -> ExactReport:
    """Hurwitz torque loop plus positive realness of (-qdot -> tau_j - tau_g)."""
    hur, pr, pmax, idx, rdeg = [], [], [], [], []
    for j in range(actuator.n):
        T = torque_loop_tf(actuator, torque, j)
        poles = T.poles()
        pm = float(poles.real.max()) if poles.size else -math.inf
        hur.append(pm < 0.0)
        pmax.append(pm)
        G = port_tf(actuator, impedance, torque, j)
        rdeg.append(G.relative_degree())
        # poles of G: those of T plus the integrator at s = 0 (positive residue needed)
        gp = G.poles()
        off_zero = gp[np.abs(gp) > 1e-9 * max(1.0, float(np.abs(gp).max(initial=0.0)))]
        poles_ok = bool(np.all(off_zero.real < 0.0))
        n_zero = gp.size - off_zero.size
        residue_ok = True
        if n_zero > 1:
            poles_ok = False
        elif n_zero == 1:
            den1 = G.den[1:] if G.den[0] == 0.0 else P.polydiv(G.den, np.array([0.0, 1.0]))[0]
            residue_ok = float(G.num[0] / den1[0]) > 0.0
        g = G(1j * omega)
        idx.append(float(np.min(g.real / np.abs(g))))
        ok = poles_ok and residue_ok and rdeg[-1] <= 1 and _nonneg_on_positive_axis(_re_poly(G))
        pr.append(ok)
    return ExactReport(all(hur), all(pr), pmax, idx, rdeg, pr)


def sigma_min(law: str, actuator: ActuatorParams, impedance: ImpedanceGains,
              condition: "callable | None" = None, sigma_max: float = 1e4, **tuning_kw: float) -> float:
    """Smallest sigma above which the sufficient condition holds with the tuning
    rule (46)/(47) (e.g. (48): sigma > 5.52 for K_j = 200 in Sec. V-A).

    Returns ``inf`` if it does not hold up to ``sigma_max``.
    """
    from .tuning import gains_from_sigma  # local: tuning imports nothing from here

    def holds(s: float) -> bool:
        tg = gains_from_sigma(law, actuator, s, **tuning_kw)
        return sufficient_condition(actuator, impedance, tg).satisfied

    grid = np.logspace(-3, math.log10(sigma_max), 400)
    ok = np.array([holds(s) for s in grid])
    if not ok[-1]:
        return math.inf
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return 0.0
    lo, hi = grid[bad[-1]], grid[bad[-1] + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if holds(mid) else (mid, hi)
    return hi
