"""Passivity conditions (25)-(27), (39), (48), the exact positive-real check, and the
exact check against the energy a simulated controller port actually exchanges."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from svea_control.core import (ActuatorParams, ImpedanceGains, JointEstimate, TorqueGains, TorqueLoopInput,
                               exact_check, gains_from_sigma, make_torque_controller, port_tf, sigma_min,
                               sufficient_condition)

B = 1.62


def svea(K_j, D_j=10.0, B_=B):
    return ActuatorParams.create(B=B_, K_j=K_j, D_j=D_j)


def sea(K_j, B_=B):
    return ActuatorParams.create(B=B_, K_j=K_j, D_j=0.0)


# --------------------------------------------------------------------------------------
# Sec. V-A: (39) under rule (47) is (48)
# --------------------------------------------------------------------------------------

def f48(K_j, sigma):
    """(48) for M = 1, B = 1.62, D_j = 10, K_p = 100, K_d = 20."""
    return sigma**2 - sigma - (5.0 + 0.1 * K_j)


def test_39_under_rule_47_is_48_on_a_dense_grid():
    imp = ImpedanceGains.create(100.0, 20.0)
    checked = 0
    for K_j in np.linspace(100.0, 500.0, 21):
        act = svea(K_j)
        for sigma in np.linspace(0.5, 12.0, 116):
            f = f48(K_j, sigma)
            if abs(f) < 1e-9:
                continue
            rep = sufficient_condition(act, imp, gains_from_sigma("svea_tc_df", act, sigma))
            assert rep.satisfied == (f > 0.0), (K_j, sigma)
            # (39) LHS = D^2 K_d L_p^2 - (D K_p + K K_d) L_p - D K_d L_i  with (47)
            #          = K_d sigma^2 * (48)
            assert rep.values["(39)"][0] == pytest.approx(20.0 * sigma**2 * f, rel=1e-9, abs=1e-9)
            checked += 1
    assert checked > 2000


def test_48_for_the_velocity_source_law_with_tuned_servo():
    # (45): svea_tc_vs tuned from sigma has the (47) effective gains -> same (48)
    imp = ImpedanceGains.create(100.0, 20.0)
    for K_j in (100.0, 300.0, 500.0):
        act = svea(K_j)
        for sigma in np.linspace(2.0, 10.0, 33):
            f = f48(K_j, sigma)
            if abs(f) < 1e-9:
                continue
            tg = gains_from_sigma("svea_tc_vs", act, sigma, P_w=37.0)
            assert sufficient_condition(act, imp, tg).satisfied == (f > 0.0)


@pytest.mark.parametrize("K_j", [100.0, 200.0, 300.0, 400.0, 500.0])
def test_sigma_min_is_positive_root_of_48(K_j):
    act = svea(K_j)
    root = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * (5.0 + 0.1 * K_j)))
    got = sigma_min("svea_tc_df", act, ImpedanceGains.create(100.0, 20.0))
    assert got == pytest.approx(root, rel=1e-9)


def test_sigma_min_paper_value_for_K_j_200():
    got = sigma_min("svea_tc_df", svea(200.0), ImpedanceGains.create(100.0, 20.0))
    assert got == pytest.approx(5.5249, abs=1e-4)   # "requires sigma > 5.5" (Sec. V-A)
    assert 5.0 < got < 6.0                          # Fig. 9: sigma = 5 fails, 6 holds


@pytest.mark.parametrize("K_p,K_d", [(100.0, 5.0), (100.0, 20.0), (50.0, 10.0)])
def test_sigma_min_sea_rule_46(K_p, K_d):
    # Under (46) (L_d = s^2/K, L_p = L_i = s^3/K):
    #   (25) = (s^3/K)(s^2 - 1)
    #   (26) = (s^2/K)(K_d s^2 - K_d s - K_p)
    #   (27) = (s^3/K)(K_d s^3 - 2 K_d s^2 + K_p), > 0 for all s > 0 when K_p > (32/27) K_d
    # so sigma_min = max(1, positive root of s^2 - s - K_p/K_d), independent of K_j.
    assert K_p > 32.0 / 27.0 * K_d
    want = max(1.0, 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * K_p / K_d)))
    for K_j in (150.0, 400.0):
        assert sigma_min("sea_tc_df", sea(K_j), ImpedanceGains.create(K_p, K_d)) == pytest.approx(want, rel=1e-9)


# --------------------------------------------------------------------------------------
# Table III (and the Sec. V-B simulation gains) satisfy the conditions
# --------------------------------------------------------------------------------------

def sea_conditions(K, K_p, K_d, L_d, L_p, L_i):
    return (K * L_d * L_p - L_i,                                   # (25)
            K * K_d * L_d**2 - (K_d * L_p + K_p * L_d),            # (26)
            K * K_d * L_p**2 + K_p * L_i - 2 * K * K_d * L_d * L_i)  # (27)


def cond39(K, D, K_p, K_d, L_p, L_i):
    return D**2 * K_d * L_p**2 - (D * K_p + K * K_d) * L_p - D * K_d * L_i


@pytest.mark.parametrize("sigma,L_d_num,L_pi_num,K_d", [
    (11.4471, 131.0361, 1500.0, 5.0),    # Table III high gain
    (10.0, 100.0, 1000.0, 5.0),          # Table III low gain
    (21.5443, 464.2, 10000.0, 20.0),     # Sec. V-B simulation, Fig. 12a
    (21.5443, 464.2, 10000.0, 5.0),      # Fig. 12b
])
def test_sea_paper_gain_sets_satisfy_25_27(sigma, L_d_num, L_pi_num, K_d):
    K = 400.0
    vals = sea_conditions(K, 100.0, K_d, L_d_num / K, L_pi_num / K, L_pi_num / K)
    assert all(v > 0 for v in vals)
    act = sea(K)
    imp = ImpedanceGains.create(100.0, K_d)
    rep = sufficient_condition(act, imp, gains_from_sigma("sea_tc_df", act, sigma))
    assert rep.satisfied and rep.margin > 0
    assert exact_check(act, imp, gains_from_sigma("sea_tc_df", act, sigma)).positive_real


def test_svea_table_iii_satisfies_39():
    K, D = 400.0, 10.0
    assert cond39(K, D, 100.0, 20.0, 464.1589 / D, 10000.0 / D) > 0
    act = svea(K, D)
    imp = ImpedanceGains.create(100.0, 20.0)
    tg = gains_from_sigma("svea_tc_df", act, 21.5443)
    rep = sufficient_condition(act, imp, tg)
    assert rep.satisfied
    assert rep.values["(39)"][0] == pytest.approx(cond39(K, D, 100.0, 20.0, 464.1589 / D, 10000.0 / D), rel=1e-5)
    ex = exact_check(act, imp, tg)
    assert ex.hurwitz and ex.positive_real


def test_sufficient_condition_values_are_25_27():
    K, K_p, K_d, L_d, L_p, L_i = 300.0, 80.0, 7.0, 0.4, 6.0, 9.0
    rep = sufficient_condition(sea(K), ImpedanceGains.create(K_p, K_d),
                               TorqueGains.create("sea_tc_df", L_d=L_d, L_p=L_p, L_i=L_i))
    want = sea_conditions(K, K_p, K_d, L_d, L_p, L_i)
    for key, w in zip(("(25)", "(26)", "(27)"), want):
        assert rep.values[key][0] == pytest.approx(w, rel=1e-12)
    assert rep.satisfied == all(w > 0 for w in want)


def test_sea_tc_vs_has_no_sufficient_condition():
    rep = sufficient_condition(sea(400.0), ImpedanceGains.create(100.0, 20.0),
                               TorqueGains.create("sea_tc_vs", L_p=0.05, L_i=0.4, P_w=40.0, I_w=200.0))
    assert not rep.satisfied


# --------------------------------------------------------------------------------------
# exact positive-real check against the closed-form real part, random parameter sets
# --------------------------------------------------------------------------------------

def _lu(rng, a, b):
    return float(np.exp(rng.uniform(math.log(a), math.log(b))))


def random_sea_sets(seed=12345, n=200):
    """Hurwitz (Routh on (13): L_d L_p > L_i/K, all > 0) SEA TC-DF sets."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        p = dict(B=_lu(rng, 0.5, 5.0), K=_lu(rng, 100, 1000), K_p=_lu(rng, 10, 1000), K_d=_lu(rng, 1, 50),
                 L_d=_lu(rng, 0.02, 2.0), L_p=_lu(rng, 0.5, 50), L_i=_lu(rng, 0.5, 50))
        if p["L_d"] * p["L_p"] > p["L_i"] / p["K"]:
            out.append(p)
    return out


def random_svea_sets(seed=54321, n=200):
    """Hurwitz (Routh on (19): n2 n1 > n0) SvEA TC-DF sets."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        p = dict(B=_lu(rng, 0.5, 5.0), K=_lu(rng, 100, 1000), D=_lu(rng, 1, 30), K_p=_lu(rng, 10, 1000),
                 K_d=_lu(rng, 1, 50), L_p=_lu(rng, 0.5, 200), L_i=_lu(rng, 1, 5000))
        n2, n1, n0 = p["D"] * p["L_p"], p["K"] * p["L_p"] + p["D"] * p["L_i"], p["K"] * p["L_i"]
        if n2 * n1 > n0:
            out.append(p)
    return out


def sea_objs(p):
    return (sea(p["K"], p["B"]), ImpedanceGains.create(p["K_p"], p["K_d"]),
            TorqueGains.create("sea_tc_df", L_d=p["L_d"], L_p=p["L_p"], L_i=p["L_i"]))


def svea_objs(p):
    return (svea(p["K"], p["D"], p["B"]), ImpedanceGains.create(p["K_p"], p["K_d"]),
            TorqueGains.create("svea_tc_df", L_p=p["L_p"], L_i=p["L_i"]))


def sea_a(p):
    """(33)-(35)."""
    K, K_p, K_d, L_d, L_p, L_i = (p[k] for k in ("K", "K_p", "K_d", "L_d", "L_p", "L_i"))
    a6 = K * K_d * L_d**2 - K_d * L_p - K_p * L_d
    a4 = K * K_d * L_p**2 + K_p * L_i - 2 * K * K_d * L_d * L_i
    a2 = K * K_d * L_i**2
    return a6, a4, a2


def sea_pr_truth(p):
    """a6 x^2 + a4 x + a2 >= 0 for all x = w^2 > 0 (after dividing (32) by x)?
    a2 > 0, so: a6 < 0 -> no (negative for large x); a6 = 0 -> a4 >= 0;
    a6 > 0 -> a4 >= 0, or the vertex value a2 - a4^2/(4 a6) >= 0 (discriminant <= 0).
    Returns (verdict, clearance) where clearance is the relative distance from the boundary."""
    a6, a4, a2 = sea_a(p)
    K, K_p, K_d, L_d, L_p = (p[k] for k in ("K", "K_p", "K_d", "L_d", "L_p"))
    a6_scale = K * K_d * L_d**2 + K_d * L_p + K_p * L_d
    if abs(a6) < 1e-9 * a6_scale:
        return a4 >= 0, 0.0
    if a6 < 0:
        return False, 1.0
    if a4 >= 0:
        return True, 1.0
    disc = a4**2 - 4 * a6 * a2
    return disc <= 0, abs(disc) / (a4**2 + 4 * a6 * a2)


def svea_a(p):
    """(41)-(42)."""
    K, D, K_p, K_d, L_p, L_i = (p[k] for k in ("K", "D", "K_p", "K_d", "L_p", "L_i"))
    return cond39(K, D, K_p, K_d, L_p, L_i), K_d * L_i**2


def svea_pr_truth(p):
    """a4 x + a2 >= 0 for all x > 0 with a2 > 0  <=>  a4 >= 0."""
    a4, a2 = svea_a(p)
    return a4 >= 0, abs(a4) / (abs(a4) + a2)


SEA_SETS = random_sea_sets()
SVEA_SETS = random_svea_sets()


def test_random_sea_exact_check_matches_closed_form():
    n_true = n_false = 0
    for p in SEA_SETS:
        truth, clearance = sea_pr_truth(p)
        if clearance < 1e-6:
            continue
        ex = exact_check(*sea_objs(p))
        assert ex.hurwitz
        assert ex.positive_real == truth, p
        n_true += truth
        n_false += not truth
    assert n_true > 20 and n_false > 20   # both verdicts exercised


def test_random_svea_exact_check_matches_closed_form():
    n_true = n_false = 0
    for p in SVEA_SETS:
        truth, clearance = svea_pr_truth(p)
        if clearance < 1e-6:
            continue
        ex = exact_check(*svea_objs(p))
        assert ex.hurwitz
        assert ex.positive_real == truth, p
        n_true += truth
        n_false += not truth
    assert n_true > 20 and n_false > 20


def test_random_sufficient_condition_implies_positive_real_and_sea_is_conservative():
    conservative = 0
    n_suff = 0
    for p in SEA_SETS:
        a6, a4, _ = sea_a(p)
        rep = sufficient_condition(*sea_objs(p))
        ex = exact_check(*sea_objs(p))
        # (25)-(27): (25) is Routh, (26) is a6 > 0, (27) is a4 > 0
        assert rep.satisfied == (a6 > 0 and a4 > 0 and p["K"] * p["L_d"] * p["L_p"] > p["L_i"])
        if rep.satisfied:
            n_suff += 1
            assert ex.positive_real, p
        elif ex.positive_real:
            conservative += 1
    for p in SVEA_SETS:
        rep = sufficient_condition(*svea_objs(p))
        if rep.satisfied:
            n_suff += 1
            assert exact_check(*svea_objs(p)).positive_real, p
    assert n_suff > 40
    assert conservative >= 1   # condition fails, yet the port is positive real


def test_port_real_part_sea_is_32():
    # Re G(jw) |s (K^-1 s^3 + N)|^2 = K^-1 (a6 w^6 + a4 w^4 + a2 w^2)  with (33)-(35)
    w = np.logspace(-1, 3, 17)
    s = 1j * w
    for p in SEA_SETS[:20]:
        act, imp, tg = sea_objs(p)
        G = port_tf(act, imp, tg)(s)
        N = p["L_d"] * s**2 + p["L_p"] * s + p["L_i"]
        den = np.abs(s * (s**3 / p["K"] + N)) ** 2
        a6, a4, a2 = sea_a(p)
        np.testing.assert_allclose(G.real * den * p["K"], a6 * w**6 + a4 * w**4 + a2 * w**2,
                                   rtol=1e-7, atol=1e-9 * np.max(np.abs(G) * den * p["K"]))


def test_port_real_part_svea_exact_polynomial():
    # Hand derivation for SvEA TC-DF, G = (K_d s + K_p) N19 / (s (s^3 + N19)),
    # N19 = n2 s^2 + n1 s + n0 = D L_p s^2 + (K L_p + D L_i) s + K L_i:
    #   Re[num(jw) conj(den(jw))] = c6 w^6 + c4 w^4 + c2 w^2 with
    #   c6 = K_d n2^2 - K_p n2 - K_d n1                      (= (41))
    #   c4 = K_p n0 + K_d n1^2 - 2 K_d n0 n2 = K_p K L_i + K_d (K^2 L_p^2 + D^2 L_i^2)  (> 0)
    #   c2 = K_d n0^2 = K^2 * (42)                           (> 0)
    # (the paper's (40) drops the positive middle term; the sign of the leading coefficient,
    #  hence the positive-real verdict "(41) >= 0", is the same.)
    w = np.logspace(-1, 3, 17)
    s = 1j * w
    for p in SVEA_SETS[:20]:
        K, D, K_p, K_d, L_p, L_i = (p[k] for k in ("K", "D", "K_p", "K_d", "L_p", "L_i"))
        n2, n1, n0 = D * L_p, K * L_p + D * L_i, K * L_i
        c6 = K_d * n2**2 - K_p * n2 - K_d * n1
        c4 = K_p * K * L_i + K_d * (K**2 * L_p**2 + D**2 * L_i**2)
        c2 = K_d * n0**2
        a4, a2 = svea_a(p)
        assert c6 == pytest.approx(a4, rel=1e-12) and c2 == pytest.approx(K**2 * a2, rel=1e-12)
        G = port_tf(*svea_objs(p))(s)
        den = np.abs(s * (s**3 + n2 * s**2 + n1 * s + n0)) ** 2
        np.testing.assert_allclose(G.real * den, c6 * w**6 + c4 * w**4 + c2 * w**2,
                                   rtol=1e-7, atol=1e-9 * np.max(np.abs(G) * den))


def test_sea_tc_vs_never_positive_real():
    # Sec. IV-A / [29]: SEA TC-VS does not make the port passive.  Independent truth:
    # the hand-derived G (see test_torque_laws.tf_sea_tc_vs, here with the link free)
    #   G = (W C (K_p + K_d s) + m(s)) / (s (m(s)/K + 1 + W C)),  m = B s^2 + W s,
    # has Re G(jw) < 0 somewhere.
    rng = np.random.default_rng(99)
    w = np.logspace(-3, 6, 20000)
    s = 1j * w
    tested = 0
    while tested < 15:
        B_, K, K_p, K_d = _lu(rng, 0.5, 5), _lu(rng, 100, 1000), _lu(rng, 10, 1000), _lu(rng, 1, 50)
        L_p, L_i, P_w, I_w = _lu(rng, 1e-3, 1), _lu(rng, 1e-3, 10), _lu(rng, 1, 200), _lu(rng, 1, 5000)
        den = [B_, P_w, I_w + K + K * P_w * L_p, K * (P_w * L_i + I_w * L_p), K * I_w * L_i]
        if np.roots(den).real.max() >= 0:
            continue
        W, C = P_w + I_w / s, L_p + L_i / s
        m = B_ * s**2 + W * s
        G = (W * C * (K_p + K_d * s) + m) / (s * (m / K + 1 + W * C))
        assert G.real.min() < 0
        ex = exact_check(sea(K, B_), ImpedanceGains.create(K_p, K_d),
                         TorqueGains.create("sea_tc_vs", L_p=L_p, L_i=L_i, P_w=P_w, I_w=I_w))
        assert ex.hurwitz and not ex.positive_real
        tested += 1


def test_exact_check_hurwitz_matches_routh():
    rng = np.random.default_rng(5)
    seen = {True: 0, False: 0}
    for _ in range(200):
        K, L_d, L_p, L_i = _lu(rng, 100, 1000), _lu(rng, 1e-4, 1), _lu(rng, 0.01, 10), _lu(rng, 0.1, 1000)
        routh = L_d * L_p > L_i / K
        if abs(L_d * L_p - L_i / K) < 1e-6 * L_d * L_p:
            continue
        ex = exact_check(sea(K), ImpedanceGains.create(100.0, 20.0),
                         TorqueGains.create("sea_tc_df", L_d=L_d, L_p=L_p, L_i=L_i))
        assert ex.hurwitz == routh
        if not routh:
            assert not ex.positive_real
        seen[routh] += 1
    assert seen[True] > 10 and seen[False] > 10


# --------------------------------------------------------------------------------------
# exact check against time-domain energy exchange at the port
# --------------------------------------------------------------------------------------

def hand_G(law, p, s):
    if law == "sea_tc_df":
        N = p["L_d"] * s**2 + p["L_p"] * s + p["L_i"]
        return (p["K_d"] * s + p["K_p"]) * N / (s * (s**3 / p["K"] + N))           # (31)
    n = p["D"] * p["L_p"] * s**2 + (p["K"] * p["L_p"] + p["D"] * p["L_i"]) * s + p["K"] * p["L_i"]
    return (p["K_d"] * s + p["K_p"]) / s * n / (s**3 + n)                           # (K_d s + K_p)/s (19)


def port_power(law, p, w, A=0.01, n_periods=8):
    """Impose q = A sin(w t), run the controller's continuous form with the impedance law
    tau_d = -K_p q - K_d qdot (q_d = 0) on the motor + joint, return mean(-qdot tau_j) over
    n_periods whole periods (after one discarded period).  The motor and the integrator
    start on the steady-state sinusoid predicted by hand_G, so no slow transient has to
    die out; an error anywhere shows up as a transient or a different mean power."""
    act, imp, tg = (sea_objs if law == "sea_tc_df" else svea_objs)(p)
    ctrl = make_torque_controller(act, tg)
    K, D, Bm, K_p, K_d = p["K"], p.get("D", 0.0), p["B"], p["K_p"], p["K_d"]
    jw = 1j * w
    q_h = -1j * A                        # q = Re(q_h e^{jwt})
    v_h = -jw * q_h                      # v = -qdot
    tj_h = hand_G(law, p, jw) * v_h
    e_h = -(K_p + K_d * jw) * q_h - tj_h
    th_h = tj_h / (K + D * jw) + q_h     # theta = tau_j/(D s + K) + q
    x0 = np.zeros_like(ctrl.x)
    x0[ctrl.state_names.index("xi")] = (e_h / jw).real
    y0 = np.concatenate([[th_h.real, (jw * th_h).real], x0.ravel(), [0.0]])
    shape = ctrl.x.shape

    def rhs(t, y):
        q, qd, qdd = A * math.sin(w * t), A * w * math.cos(w * t), -A * w * w * math.sin(w * t)
        th, thd = y[0], y[1]
        x = y[2:-1].reshape(shape)
        tau_j = K * (th - q) + D * (thd - qd)
        thdd = 0.0
        for _ in range(3):
            est = JointEstimate(*(np.array([v]) for v in (q, qd, qdd, th, thd, tau_j,
                                                          K * (thd - qd) + D * (thdd - qdd))))
            inp = TorqueLoopInput(est, np.array([-K_p * q - K_d * qd]), np.array([-K_p * qd - K_d * qdd]))
            tau_m = float(ctrl.output(x, inp)[0])
            thdd = (tau_m - tau_j) / Bm
        return np.concatenate([[thd, thdd], ctrl.derivative(x, inp).ravel(), [-qd * tau_j]])

    Tp = 2 * math.pi / w
    t1, t2 = Tp, (1 + n_periods) * Tp
    sol = solve_ivp(rhs, (0.0, t2), y0, t_eval=[t1, t2], method=METHOD, rtol=1e-8, atol=1e-12,
                    max_step=Tp / 20)
    assert sol.success
    return (sol.y[-1, 1] - sol.y[-1, 0]) / (t2 - t1), hand_G(law, p, jw)


METHOD = "LSODA"  # stiff (fast torque-loop poles) and smooth
W_GRID = np.logspace(-2, 4, 3000)


def _non_pr_sets():
    out = [("svea_tc_df", dict(B=1.62, K=200.0, D=10.0, K_p=100.0, K_d=20.0, L_p=25 / 10, L_i=125 / 10))]  # Fig. 9, sigma 5
    sea_bad = [p for p in SEA_SETS if not sea_pr_truth(p)[0]][:2]
    svea_bad = [p for p in SVEA_SETS if not svea_pr_truth(p)[0]][:2]
    return out + [("sea_tc_df", p) for p in sea_bad] + [("svea_tc_df", p) for p in svea_bad]


@pytest.mark.parametrize("law,p", _non_pr_sets())
def test_non_positive_real_port_generates_energy(law, p):
    objs = (sea_objs if law == "sea_tc_df" else svea_objs)(p)
    assert not exact_check(*objs).positive_real
    G = hand_G(law, p, 1j * W_GRID)
    w_star = float(W_GRID[np.argmin(G.real)])
    A = 0.01
    P_avg, G_star = port_power(law, p, w_star, A=A)
    predicted = (A * w_star) ** 2 / 2 * G_star.real
    assert predicted < 0
    assert P_avg < 0                                  # the controller port generates energy
    assert P_avg == pytest.approx(predicted, rel=0.03)


def _pr_sets():
    sea_ok = [p for p in SEA_SETS if sea_pr_truth(p)[0]][:1]
    svea_ok = [p for p in SVEA_SETS if svea_pr_truth(p)[0]][:1]
    table = dict(B=1.62, K=400.0, D=10.0, K_p=100.0, K_d=20.0, L_p=464.1589 / 10, L_i=10000.0 / 10)
    return [("sea_tc_df", sea_ok[0]), ("svea_tc_df", svea_ok[0]), ("svea_tc_df", table)]


@pytest.mark.parametrize("law,p", _pr_sets())
def test_positive_real_port_never_generates_energy(law, p):
    objs = (sea_objs if law == "sea_tc_df" else svea_objs)(p)
    assert exact_check(*objs).positive_real
    A = 0.01
    for w in (2.0, 15.0, 120.0, 900.0):
        P_avg, G = port_power(law, p, w, A=A, n_periods=4)
        scale = (A * w) ** 2 / 2 * abs(G)
        assert P_avg >= -1e-6 * scale, w
        assert P_avg == pytest.approx((A * w) ** 2 / 2 * G.real, abs=1e-4 * scale, rel=0.03)


# --------------------------------------------------------------------------------------
# PD variant (Remark 2), partial load compensation, several joints
# --------------------------------------------------------------------------------------

def test_pd_variants_exact_check():
    # L_i = 0: a2 = 0, so (32)/x = a6 x + a4 with a4 = K K_d L_p^2 > 0 -> PR iff a6 >= 0 (= (26));
    # SvEA: a4 x + 0 -> PR iff (41) >= 0.
    rng = np.random.default_rng(8)
    seen = {True: 0, False: 0}
    for _ in range(60):
        K, K_p, K_d = _lu(rng, 100, 1000), _lu(rng, 10, 1000), _lu(rng, 1, 50)
        L_d, L_p = _lu(rng, 0.02, 2), _lu(rng, 0.5, 50)
        a6 = K * K_d * L_d**2 - K_d * L_p - K_p * L_d
        ex = exact_check(sea(K), ImpedanceGains.create(K_p, K_d), TorqueGains.create("sea_tc_df", L_d=L_d, L_p=L_p))
        assert ex.hurwitz and ex.positive_real == (a6 > 0)
        seen[a6 > 0] += 1
        D, L_p2 = _lu(rng, 1, 30), _lu(rng, 0.5, 200)
        a4 = cond39(K, D, K_p, K_d, L_p2, 0.0)
        ex = exact_check(svea(K, D), ImpedanceGains.create(K_p, K_d), TorqueGains.create("svea_tc_df", L_p=L_p2))
        assert ex.hurwitz and ex.positive_real == (a4 > 0)
        seen[a4 > 0] += 1
    assert seen[True] > 10 and seen[False] > 10


def test_partial_load_compensation_exact_check_against_dense_grid():
    # load_comp = lam < 1 (no closed form in the paper).  G from the hand derivation in
    # test_torque_laws.test_port_tf_with_partial_load_compensation; truth: min Re G/|G| on a
    # dense grid (only clear-cut cases are counted).
    rng = np.random.default_rng(21)
    w = np.logspace(-4, 7, 40000)
    s = 1j * w
    seen = {True: 0, False: 0}
    for i in range(120):
        law = "sea_tc_df" if i % 2 else "svea_tc_df"
        K, K_p, K_d, lam = _lu(rng, 100, 1000), _lu(rng, 10, 1000), _lu(rng, 1, 50), rng.uniform(0, 1)
        if law == "sea_tc_df":
            D, L_d, L_p, L_i = 0.0, _lu(rng, 0.02, 2), _lu(rng, 0.5, 50), _lu(rng, 0.5, 50)
            if L_d * L_p <= L_i / K:
                continue
            tg = TorqueGains.create(law, L_d=L_d, L_p=L_p, L_i=L_i, load_comp=lam)
        else:
            D, L_d, L_p, L_i = _lu(rng, 1, 30), 0.0, _lu(rng, 0.5, 200), _lu(rng, 1, 5000)
            if D * L_p * (K * L_p + D * L_i) <= K * L_i:
                continue
            tg = TorqueGains.create(law, L_p=L_p, L_i=L_i, load_comp=lam)
        Z, C = D * s + K, L_d * s + L_p + L_i / s
        G = (C * (K_p + K_d * s) / s + (1 - lam) * s) / (s**2 / Z + C)
        r = float(np.min(G.real / np.abs(G)))     # -> 0+ at w -> 0 (integrator) when PR
        if -1e-4 <= r < 0:
            continue
        ex = exact_check(ActuatorParams.create(B=B, K_j=K, D_j=D), ImpedanceGains.create(K_p, K_d), tg)
        assert ex.hurwitz
        assert ex.positive_real == (r >= 0), (law, K, D, K_p, K_d, lam, L_d, L_p, L_i, r)
        seen[r >= 0] += 1
    assert seen[True] > 10 and seen[False] > 10


def test_multi_joint_verdicts_are_per_joint():
    # joint 0: K_j = 200, sigma = 6 satisfies (48); joint 1: K_j = 400, sigma = 6 does not
    # (36 - 6 - 45 < 0)
    act = ActuatorParams.create(B=B, K_j=[200.0, 400.0], D_j=10.0)
    imp = ImpedanceGains.create(100.0, 20.0, n=2)
    tg = gains_from_sigma("svea_tc_df", act, 6.0)
    rep = sufficient_condition(act, imp, tg)
    assert not rep.satisfied and "joint 1" in rep.worst
    assert rep.values["(39)"][0] > 0 > rep.values["(39)"][1]
    ex = exact_check(act, imp, tg)
    assert ex.per_joint_pr == [True, False] and not ex.positive_real
    tg2 = gains_from_sigma("svea_tc_df", act, [6.0, 8.0])     # 64 - 8 - 45 > 0
    assert sufficient_condition(act, imp, tg2).satisfied
    assert exact_check(act, imp, tg2).positive_real


def test_sea_conditions_are_not_claimed_for_a_viscous_joint():
    """(25)-(27) are derived for D_j = 0: on a joint with D_j > 0 the SEA TC-DF gets no
    verdict from them, and the guard refuses it (unless allow_unsafe_gains)."""
    from svea_control.core import ActuatorParams, ImpedanceGains, gains_from_sigma, sufficient_condition
    from svea_control.core.guard import check_gains

    act = ActuatorParams.create(B=1.62, K_j=400.0, D_j=10.0)
    imp = ImpedanceGains.create(100.0, 20.0)
    tg = gains_from_sigma("sea_tc_df", act, 21.5443)
    c = sufficient_condition(act, imp, tg)
    assert not c.satisfied and "derived for D_j = 0" in c.reason() and "D_j = 10" in c.reason()
    v = check_gains(act, imp, tg)
    assert not v.accepted and "svea_tc_df" in v.reason
    assert check_gains(act, imp, tg, allow_unsafe=True).accepted
