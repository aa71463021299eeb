"""Inner torque loops against the paper's closed-loop transfer functions.

Every law is run with the link clamped (q = qdot = qddot = 0) on the motor/joint
dynamics (4)-(5) without friction,

    B thetaddot = tau_m - tau_j,   tau_j = K_j (theta - q) + D_j (thetadot - qdot),

driven by the real controller object -- either its continuous form
``output``/``derivative`` integrated together with the motor by ``solve_ivp``,
or the discrete ``step`` at a small period with the motor propagated exactly
under the zero-order-held tau_m.  The joint torque is compared with the step
response of the closed torque loop written out below from the paper:
(13) SEA TC-DF, (19) SvEA TC-DF, (45) SvEA TC-VS, and a hand derivation for
SEA TC-VS.  The frequency-response functions ``torque_loop_tf`` / ``port_tf``
are checked against the same hand-written rational functions and (31).
"""

import numpy as np
import pytest
from scipy import signal
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from svea_control.core import (ActuatorParams, ConfigError, ImpedanceGains, JointEstimate, TorqueGains,
                               TorqueLoopInput, gains_from_sigma, make_torque_controller, port_tf,
                               torque_loop_tf)
from svea_control.core.torque import SeaTcDf, SeaTcVs, SveaTcDf, SveaTcVs

# Table II
B, KJ, DJ = 1.62, 400.0, 10.0
SEA = ActuatorParams.create(B=B, K_j=KJ, D_j=0.0)
SVEA = ActuatorParams.create(B=B, K_j=KJ, D_j=DJ)


# --------------------------------------------------------------------------------------
# hand-written closed loops (descending powers of s, as scipy.signal wants)
# --------------------------------------------------------------------------------------

def tf13(K, L_d, L_p, L_i):
    """(13): (L_d s^2 + L_p s + L_i) / (K^-1 s^3 + L_d s^2 + L_p s + L_i)."""
    return [L_d, L_p, L_i], [1.0 / K, L_d, L_p, L_i]


def tf13_no_ref_derivative(K, L_d, L_p, L_i):
    """(13) when tau_d_dot is fed as 0 (the L_d s tau_d part of e_tau' is missing):
    u = -L_d tau_j' + L_p e + L_i int e  =>  (L_p s + L_i) / (same denominator)."""
    return [L_p, L_i], [1.0 / K, L_d, L_p, L_i]


def tf19(K, D, L_p, L_i):
    """(19): (D L_p s^2 + (K L_p + D L_i) s + K L_i) / (s^3 + same)."""
    n = [D * L_p, K * L_p + D * L_i, K * L_i]
    return n, [1.0] + n


def tf45(K, D, L_p, P_w, I_w):
    """(45): SvEA TC-DF loop (19) with L_p' = L_p P_w and L_i' = L_p I_w."""
    return tf19(K, D, L_p * P_w, L_p * I_w)


def tf_sea_tc_vs(B_, K, L_p, L_i, P_w, I_w):
    """SEA TC-VS (37)-(38), derived by hand.

    tau_m = W (thetadot_d - s theta),  W = P_w + I_w/s           (velocity PI servo)
    thetadot_d = C (tau_d - tau_j),     C = L_p + L_i/s           (torque PI)
    B s^2 theta = tau_m - tau_j,        tau_j = K theta           (SEA, q = 0)

    Substituting theta = tau_j/K:
        tau_j (B s^2/K + W s/K + 1 + W C) = W C tau_d.
    Multiplying by K s^2 (W s = P_w s + I_w, C s = L_p s + L_i):
        num = K (P_w s + I_w)(L_p s + L_i)
            = K P_w L_p s^2 + K (P_w L_i + I_w L_p) s + K I_w L_i
        den = B s^4 + (P_w s + I_w) s^2 + K s^2 + num
            = B s^4 + P_w s^3 + (I_w + K + K P_w L_p) s^2 + K (P_w L_i + I_w L_p) s + K I_w L_i
    """
    num = [K * P_w * L_p, K * (P_w * L_i + I_w * L_p), K * I_w * L_i]
    den = [B_, P_w, I_w + K + K * P_w * L_p, K * (P_w * L_i + I_w * L_p), K * I_w * L_i]
    return num, den


def hurwitz(den):
    return bool(np.all(np.roots(den).real < 0.0))


def step_ref(numden, t):
    _, y = signal.step(numden, T=t)
    return y


# --------------------------------------------------------------------------------------
# plants
# --------------------------------------------------------------------------------------

def _est(th, thd, thdd, K, D):
    z = np.zeros(1)
    tau_j = np.array([K * th + D * thd])
    tau_j_dot = np.array([K * thd + D * thdd])
    return JointEstimate(q=z, qdot=z, qddot=z, theta=np.array([th]), thetadot=np.array([thd]),
                         tau_j=tau_j, tau_j_dot=tau_j_dot)


def simulate_continuous(ctrl, act, t, tau_d=1.0, thd0=0.0):
    """solve_ivp of motor (theta, thetadot) + controller state, link clamped."""
    K, D, Bm = float(act.K_j[0]), float(act.D_j[0]), float(act.B[0])
    shape = ctrl.x.shape
    td = np.array([tau_d])
    zero = np.zeros(1)

    def rhs(_t, y):
        th, thd = y[0], y[1]
        x = y[2:].reshape(shape)
        thdd = 0.0
        # tau_j_dot = K thetadot + D thetaddot depends on tau_m: fixed point (exact in one
        # pass when D = 0, and the SvEA laws do not read tau_j_dot at all)
        for _ in range(3):
            inp = TorqueLoopInput(_est(th, thd, thdd, K, D), td, zero)
            tau_m = float(ctrl.output(x, inp)[0])
            thdd = (tau_m - (K * th + D * thd)) / Bm
        xdot = ctrl.derivative(x, inp)
        return np.concatenate([[thd, thdd], xdot.ravel()])

    y0 = np.zeros(2 + ctrl.x.size)
    y0[1] = thd0
    sol = solve_ivp(rhs, (t[0], t[-1]), y0, t_eval=t, method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.success
    return K * sol.y[0] + D * sol.y[1]


def simulate_discrete(ctrl, act, dt, n_steps, tau_d=1.0, tau_d_dot0=0.0):
    """ctrl.step at period dt; the motor is propagated exactly for the held tau_m."""
    K, D, Bm = float(act.K_j[0]), float(act.D_j[0]), float(act.B[0])
    # augmented ZOH: d/dt [theta, thetadot, tau_m] = [[0,1,0],[-K/B,-D/B,1/B],[0,0,0]]
    M = np.zeros((3, 3))
    M[0, 1] = 1.0
    M[1, 0], M[1, 1], M[1, 2] = -K / Bm, -D / Bm, 1.0 / Bm
    E = expm(M * dt)
    Phi, Gam = E[:2, :2], E[:2, 2]
    xp = np.zeros(2)
    thdd = 0.0
    out = np.empty(n_steps + 1)
    td = np.array([tau_d])
    for k in range(n_steps):
        th, thd = xp
        out[k] = K * th + D * thd
        tdd = np.array([tau_d_dot0 if k == 0 else 0.0])
        tau_m = float(ctrl.step(TorqueLoopInput(_est(th, thd, thdd, K, D), td, tdd), dt)[0])
        thdd = (tau_m - out[k]) / Bm
        xp = Phi @ xp + Gam * tau_m
    out[n_steps] = K * xp[0] + D * xp[1]
    return out


# --------------------------------------------------------------------------------------
# step responses, continuous form
# --------------------------------------------------------------------------------------

T_CONT = np.linspace(0.0, 1.0, 1001)
TOL = 1e-5  # relative to the 1 Nm step (observed error ~1e-9)


def test_sea_tc_df_step_matches_13_with_reference_impulse():
    # sigma = 10, Table III low-gain set: L_d = 100/K_j, L_p = L_i = 1000/K_j
    tg = gains_from_sigma("sea_tc_df", SEA, 10.0)
    L_d, L_p, L_i = 100 / KJ, 1000 / KJ, 1000 / KJ
    ref = tf13(KJ, L_d, L_p, L_i)
    assert hurwitz(ref[1])
    # The true tau_d_dot of a step is a Dirac: B*L_d*delta(t) in tau_m, i.e. the motor
    # velocity jumps by L_d at t = 0+.  After that tau_d_dot = 0.
    y = simulate_continuous(SeaTcDf(SEA, tg), SEA, T_CONT, thd0=L_d)
    np.testing.assert_allclose(y, step_ref(ref, T_CONT), atol=TOL, rtol=0)
    assert abs(y[-1] - 1.0) < 0.1  # it actually tracks the step


def test_sea_tc_df_step_without_reference_derivative():
    tg = gains_from_sigma("sea_tc_df", SEA, 14.0)
    s = 14.0
    ref = tf13_no_ref_derivative(KJ, s**2 / KJ, s**3 / KJ, s**3 / KJ)
    assert hurwitz(ref[1])
    y = simulate_continuous(SeaTcDf(SEA, tg), SEA, T_CONT)
    np.testing.assert_allclose(y, step_ref(ref, T_CONT), atol=TOL, rtol=0)


@pytest.mark.parametrize("sigma", [5.0, 11.0, 21.5443])
def test_svea_tc_df_step_matches_19(sigma):
    tg = gains_from_sigma("svea_tc_df", SVEA, sigma)
    ref = tf19(KJ, DJ, sigma**2 / DJ, sigma**3 / DJ)
    assert hurwitz(ref[1])
    y = simulate_continuous(SveaTcDf(SVEA, tg), SVEA, T_CONT)
    np.testing.assert_allclose(y, step_ref(ref, T_CONT), atol=TOL, rtol=0)


@pytest.mark.parametrize("sigma,P_w", [(8.0, 20.0), (15.0, 50.0)])
def test_svea_tc_vs_step_matches_45(sigma, P_w):
    tg = gains_from_sigma("svea_tc_vs", SVEA, sigma, P_w=P_w)
    L_p, I_w = sigma**2 / (DJ * P_w), sigma * P_w
    ref = tf45(KJ, DJ, L_p, P_w, I_w)
    # (45) with this tuning is the (47)-tuned SvEA TC-DF loop
    ref19 = tf19(KJ, DJ, sigma**2 / DJ, sigma**3 / DJ)
    np.testing.assert_allclose(ref[0], ref19[0], rtol=1e-12)
    assert hurwitz(ref[1])
    y = simulate_continuous(SveaTcVs(SVEA, tg), SVEA, T_CONT)
    np.testing.assert_allclose(y, step_ref(ref, T_CONT), atol=TOL, rtol=0)


@pytest.mark.parametrize("sigma,P_w,I_w", [(15.0, 30.0, 300.0), (8.0, 60.0, 1500.0)])
def test_sea_tc_vs_step_matches_hand_derivation(sigma, P_w, I_w):
    tg = gains_from_sigma("sea_tc_vs", SEA, sigma, P_w=P_w, I_w=I_w)
    ref = tf_sea_tc_vs(B, KJ, 2 * sigma / KJ, sigma**2 / KJ, P_w, I_w)
    assert hurwitz(ref[1])
    t = np.linspace(0.0, 2.0, 1001)
    y = simulate_continuous(SeaTcVs(SEA, tg), SEA, t)
    np.testing.assert_allclose(y, step_ref(ref, t), atol=TOL, rtol=0)


def test_sea_tc_vs_explicit_gains_step():
    tg = TorqueGains.create("sea_tc_vs", L_p=0.05, L_i=0.4, P_w=40.0, I_w=200.0)
    ref = tf_sea_tc_vs(B, KJ, 0.05, 0.4, 40.0, 200.0)
    assert hurwitz(ref[1])
    t = np.linspace(0.0, 2.0, 801)
    y = simulate_continuous(SeaTcVs(SEA, tg), SEA, t)
    np.testing.assert_allclose(y, step_ref(ref, t), atol=TOL, rtol=0)


# --------------------------------------------------------------------------------------
# step responses, discrete step() at dt = 1e-5
# --------------------------------------------------------------------------------------

DT = 1e-5
N_DISC = 30000  # 0.3 s
T_DISC = np.arange(N_DISC + 1) * DT
TOL_DISC = 2e-3


def test_svea_tc_df_discrete_step_matches_19():
    sigma = 21.5443
    tg = gains_from_sigma("svea_tc_df", SVEA, sigma)
    y = simulate_discrete(SveaTcDf(SVEA, tg), SVEA, DT, N_DISC)
    ref = step_ref(tf19(KJ, DJ, sigma**2 / DJ, sigma**3 / DJ), T_DISC)
    np.testing.assert_allclose(y, ref, atol=TOL_DISC, rtol=0)


def test_sea_tc_df_discrete_step_matches_13():
    # the Dirac of tau_d_dot enters as tau_d_dot = 1/dt on the first sample
    tg = gains_from_sigma("sea_tc_df", SEA, 10.0)
    y = simulate_discrete(SeaTcDf(SEA, tg), SEA, DT, N_DISC, tau_d_dot0=1.0 / DT)
    ref = step_ref(tf13(KJ, 100 / KJ, 1000 / KJ, 1000 / KJ), T_DISC)
    np.testing.assert_allclose(y, ref, atol=TOL_DISC, rtol=0)


def test_svea_tc_vs_discrete_step_matches_45():
    sigma, P_w = 15.0, 50.0
    tg = gains_from_sigma("svea_tc_vs", SVEA, sigma, P_w=P_w)
    y = simulate_discrete(SveaTcVs(SVEA, tg), SVEA, DT, N_DISC)
    ref = step_ref(tf45(KJ, DJ, sigma**2 / (DJ * P_w), P_w, sigma * P_w), T_DISC)
    np.testing.assert_allclose(y, ref, atol=TOL_DISC, rtol=0)


# --------------------------------------------------------------------------------------
# torque_loop_tf / port_tf against the hand-written rational functions
# --------------------------------------------------------------------------------------

W = np.array([0.1, 1.0, 7.0, 40.0, 300.0, 5000.0])
S_ = 1j * W


def polyval_desc(c, s):
    return np.polyval(np.asarray(c, dtype=float), s)


def ratio(numden, s):
    return polyval_desc(numden[0], s) / polyval_desc(numden[1], s)


def test_torque_loop_tf_sea_tc_df_is_13():
    tg = TorqueGains.create("sea_tc_df", L_d=0.3, L_p=4.0, L_i=2.0)
    got = torque_loop_tf(SEA, tg)(S_)
    np.testing.assert_allclose(got, ratio(tf13(KJ, 0.3, 4.0, 2.0), S_), rtol=1e-10)


def test_torque_loop_tf_svea_tc_df_is_19():
    tg = TorqueGains.create("svea_tc_df", L_p=12.0, L_i=50.0)
    got = torque_loop_tf(SVEA, tg)(S_)
    np.testing.assert_allclose(got, ratio(tf19(KJ, DJ, 12.0, 50.0), S_), rtol=1e-10)


def test_torque_loop_tf_svea_tc_vs_is_45():
    tg = TorqueGains.create("svea_tc_vs", L_p=0.4, P_w=25.0, I_w=120.0)
    got = torque_loop_tf(SVEA, tg)(S_)
    np.testing.assert_allclose(got, ratio(tf45(KJ, DJ, 0.4, 25.0, 120.0), S_), rtol=1e-10)


def test_torque_loop_tf_sea_tc_vs_is_hand_derivation():
    tg = TorqueGains.create("sea_tc_vs", L_p=0.05, L_i=0.4, P_w=40.0, I_w=200.0)
    got = torque_loop_tf(SEA, tg)(S_)
    np.testing.assert_allclose(got, ratio(tf_sea_tc_vs(B, KJ, 0.05, 0.4, 40.0, 200.0), S_), rtol=1e-10)


@pytest.mark.parametrize("law,act,kw,tf", [
    ("sea_tc_df", SEA, dict(L_d=0.3, L_p=4.0, L_i=2.0), lambda: tf13(KJ, 0.3, 4.0, 2.0)),
    ("svea_tc_df", SVEA, dict(L_p=12.0, L_i=50.0), lambda: tf19(KJ, DJ, 12.0, 50.0)),
])
def test_port_tf_is_31(law, act, kw, tf):
    # (31) and its SvEA form: G = (K_d s + K_p)/s * T(s)   (load_comp = 1)
    K_p, K_d = 100.0, 20.0
    imp = ImpedanceGains.create(K_p, K_d)
    tg = TorqueGains.create(law, **kw)
    got = port_tf(act, imp, tg)(S_)
    want = (K_d * S_ + K_p) / S_ * ratio(tf(), S_)
    np.testing.assert_allclose(got, want, rtol=1e-10)


def test_port_tf_sea_written_out_as_31():
    # (31) literally: s^-1 (K^-1 s^3 + L_d s^2 + L_p s + L_i)^-1 (K_d s + K_p)(L_d s^2 + L_p s + L_i)
    K_p, K_d, L_d, L_p, L_i = 100.0, 5.0, 131.0361 / KJ, 1500 / KJ, 1500 / KJ
    N = L_d * S_**2 + L_p * S_ + L_i
    want = (K_d * S_ + K_p) * N / (S_ * (S_**3 / KJ + N))
    got = port_tf(SEA, ImpedanceGains.create(K_p, K_d), TorqueGains.create("sea_tc_df", L_d=L_d, L_p=L_p, L_i=L_i))
    np.testing.assert_allclose(got(S_), want, rtol=1e-10)


@pytest.mark.parametrize("act,law,kw", [
    (SEA, "sea_tc_df", dict(L_d=0.3, L_p=4.0, L_i=2.0)),
    (SVEA, "svea_tc_df", dict(L_p=12.0, L_i=50.0)),
])
def test_port_tf_with_partial_load_compensation(act, law, kw):
    # load_comp = lam: tau_m = tau_j + lam B qddot + B u  =>  thetaddot = lam qddot + u.
    # theta = tau_j/Z + q with Z = D_j s + K_j, so  s^2 tau_j / Z = u - (1 - lam) s^2 q.
    # With u = C (tau_d - tau_j), tau_d = -(K_p + K_d s) q and v = -qdot = -s q:
    #   G = tau_j / v = [C (K_p + K_d s)/s + (1 - lam) s] / (s^2/Z + C)
    lam, K_p, K_d = 0.6, 100.0, 20.0
    tg = TorqueGains.create(law, load_comp=lam, **kw)
    L_d, L_p, L_i = kw.get("L_d", 0.0), kw["L_p"], kw["L_i"]
    Z = float(act.D_j[0]) * S_ + KJ
    C = L_d * S_ + L_p + L_i / S_
    want = (C * (K_p + K_d * S_) / S_ + (1 - lam) * S_) / (S_**2 / Z + C)
    got = port_tf(act, ImpedanceGains.create(K_p, K_d), tg)(S_)
    np.testing.assert_allclose(got, want, rtol=1e-10)


# --------------------------------------------------------------------------------------
# discrete controller features
# --------------------------------------------------------------------------------------

def _inp(tau_d, tau_j=0.0, n=1):
    z = np.zeros(n)
    tj = np.full(n, tau_j)
    return TorqueLoopInput(JointEstimate(z, z, z, z, z, tj, z), np.full(n, tau_d), z)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_saturation_at_tau_m_max(sign):
    act = ActuatorParams.create(B=B, K_j=KJ, D_j=DJ, tau_m_max=100.0)
    c = SveaTcDf(act, gains_from_sigma("svea_tc_df", act, 21.5443))
    # B L_p * e = 1.62 * 46.4 * 10 >> 100
    tau = c.step(_inp(sign * 10.0), 1e-3)
    assert tau[0] == pytest.approx(sign * 100.0)
    assert c.saturated[0]
    assert abs(c.tau_m_unsat[0]) == pytest.approx(B * 21.5443**2 / DJ * 10.0, rel=1e-9)
    # a small demand is not clipped
    c.reset()
    tau = c.step(_inp(sign * 0.5), 1e-3)
    assert tau[0] == pytest.approx(sign * B * 21.5443**2 / DJ * 0.5, rel=1e-9)
    assert not c.saturated[0]


@pytest.mark.parametrize("law,act,kw", [
    ("svea_tc_df", SVEA, dict(L_p=40.0, L_i=800.0)),
    ("sea_tc_df", SEA, dict(L_d=0.5, L_p=4.0, L_i=4.0)),
])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_anti_windup_freezes_integrator_pushing_into_saturation(law, act, kw, sign):
    lim = ActuatorParams.create(B=act.B, K_j=act.K_j, D_j=act.D_j, tau_m_max=20.0)
    dt, n = 1e-3, 50
    c = make_torque_controller(lim, TorqueGains.create(law, **kw))
    free = make_torque_controller(act, TorqueGains.create(law, **kw))  # no limit
    xi = c.state_names.index("xi")
    for _ in range(n):
        tau = c.step(_inp(sign * 50.0), dt)
        free.step(_inp(sign * 50.0), dt)
        assert tau[0] == pytest.approx(sign * 20.0)
    assert c.x[xi, 0] == 0.0                      # frozen while pushing further
    assert free.x[xi, 0] == pytest.approx(sign * 50.0 * n * dt)   # int(e) = e t without a limit


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_anti_windup_lets_integrator_unwind(sign):
    lim = ActuatorParams.create(B=B, K_j=KJ, D_j=DJ, tau_m_max=20.0)
    c = SveaTcDf(lim, TorqueGains.create("svea_tc_df", L_p=1.0, L_i=10.0))
    xi = c.state_names.index("xi")
    c.x[xi] = sign * 10.0            # wound up: B L_i xi = 162 >> 20
    dt = 1e-3
    e = -sign * 1.0                  # error now opposes the saturated output
    tau = c.step(_inp(e), dt)
    assert tau[0] == pytest.approx(sign * 20.0) and c.saturated[0]
    assert c.x[xi, 0] == pytest.approx(sign * 10.0 + e * dt)   # integrates (unwinds)


def _random_inp(rng, n):
    v = [rng.normal(size=n) for _ in range(7)]
    return TorqueLoopInput(JointEstimate(*v), rng.normal(size=n), rng.normal(size=n))


@pytest.mark.parametrize("law,act,old,new", [
    ("svea_tc_df", SVEA, dict(L_p=10.0, L_i=100.0), dict(L_p=46.0, L_i=1000.0)),
    ("sea_tc_df", SEA, dict(L_d=0.25, L_p=2.5, L_i=2.5), dict(L_d=1.16, L_p=25.0, L_i=25.0)),
    ("svea_tc_vs", SVEA, dict(L_p=0.5, P_w=20.0, I_w=100.0), dict(L_p=0.2, P_w=50.0, I_w=700.0)),
    ("sea_tc_vs", SEA, dict(L_p=0.05, L_i=0.4, P_w=40.0, I_w=200.0), dict(L_p=0.1, L_i=1.0, P_w=60.0, I_w=500.0)),
])
def test_bumpless_set_gains(law, act, old, new):
    rng = np.random.default_rng(7)
    c = make_torque_controller(act, TorqueGains.create(law, **old))
    for _ in range(20):
        c.step(_random_inp(rng, 1), 1e-3)
    assert np.any(c.x != 0.0)
    inp = _random_inp(rng, 1)
    before = c.output(c.x, inp).copy()
    c.set_gains(TorqueGains.create(law, **new), inp)
    np.testing.assert_allclose(c.output(c.x, inp), before, rtol=1e-12, atol=1e-12)
    assert c.gains.L_p[0] == new["L_p"]
    # without inp the switch is a plain swap: the output jumps (the test above can fail)
    c2 = make_torque_controller(act, TorqueGains.create(law, **old))
    c2.x = c.x.copy()
    b2 = c2.output(c2.x, inp).copy()
    c2.set_gains(TorqueGains.create(law, **new))
    assert abs(c2.output(c2.x, inp)[0] - b2[0]) > 1e-6


def test_bumpless_set_gains_multi_joint():
    act = ActuatorParams.create(B=[1.62, 1.0], K_j=[400.0, 200.0], D_j=[10.0, 5.0])
    rng = np.random.default_rng(3)
    c = SveaTcDf(act, gains_from_sigma("svea_tc_df", act, [10.0, 8.0]))
    for _ in range(10):
        c.step(_random_inp(rng, 2), 1e-3)
    inp = _random_inp(rng, 2)
    before = c.output(c.x, inp).copy()
    c.set_gains(gains_from_sigma("svea_tc_df", act, [21.5, 5.0]), inp)
    np.testing.assert_allclose(c.output(c.x, inp), before, rtol=1e-12, atol=1e-12)


def test_set_gains_rejects_wrong_law():
    c = SveaTcDf(SVEA, gains_from_sigma("svea_tc_df", SVEA, 10.0))
    with pytest.raises(ConfigError, match="law"):
        c.set_gains(gains_from_sigma("sea_tc_df", SVEA, 10.0))


# --------------------------------------------------------------------------------------
# D_j = 0 given to the SvEA laws
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("cls,kw", [
    (SveaTcDf, dict(L_p=10.0, L_i=100.0)),
    (SveaTcVs, dict(L_p=0.5, P_w=20.0, I_w=100.0)),
])
def test_svea_controller_rejects_sea_actuator(cls, kw):
    with pytest.raises(ConfigError) as ei:
        cls(SEA, TorqueGains.create(cls.law, **kw))
    assert "D_j" in str(ei.value)


@pytest.mark.parametrize("law", ["svea_tc_df", "svea_tc_vs"])
def test_make_torque_controller_rejects_sea_actuator(law):
    kw = dict(L_p=10.0, L_i=100.0) if law == "svea_tc_df" else dict(L_p=0.5, P_w=20.0, I_w=100.0)
    with pytest.raises(ConfigError, match="D_j"):
        make_torque_controller(SEA, TorqueGains.create(law, **kw))


@pytest.mark.parametrize("law,act,kw", [
    ("sea_tc_df", SEA, dict(L_d=0.3, L_p=4.0, L_i=2.0)),
    ("svea_tc_df", SVEA, dict(L_p=12.0, L_i=50.0)),
])
def test_load_comp_scales_the_B_qddot_cancellation(law, act, kw):
    # (10)/(16): tau_m contains load_comp * B * qddot and nothing else depends on load_comp
    rng = np.random.default_rng(11)
    inp = _random_inp(rng, 1)
    full = make_torque_controller(act, TorqueGains.create(law, **kw))
    part = make_torque_controller(act, TorqueGains.create(law, load_comp=0.25, **kw))
    x = rng.normal(size=full.x.shape)
    diff = part.output(x, inp) - full.output(x, inp)
    np.testing.assert_allclose(diff, (0.25 - 1.0) * B * inp.est.qddot, rtol=1e-12)


def test_svea_tc_vs_load_comp_scales_the_B_qddot_term():
    # (43)-(44): tau_m = P_w (B L_p e + w) + I_w phi with w = (v - I_w z)/P_w and
    # v = load_comp B qddot + tau_j + ...: an extra link acceleration a adds load_comp*B*a.
    rng = np.random.default_rng(12)
    c = SveaTcVs(SVEA, TorqueGains.create("svea_tc_vs", L_p=0.4, P_w=25.0, I_w=120.0, load_comp=0.7))
    x = rng.normal(size=c.x.shape)
    inp = _random_inp(rng, 1)
    base = c.output(x, inp)
    inp.est.qddot = inp.est.qddot + 2.0
    np.testing.assert_allclose(c.output(x, inp) - base, 0.7 * B * 2.0, rtol=1e-12)
