"""Gravity models: tau_g and its derivatives along a trajectory."""

import math

import numpy as np
import pytest

from svea_control.core import GravityParams, NoGravity, PendulumGravity, make_gravity

MGL = np.array([2.0 * 0.5 * 9.81, 1.0 * 0.3 * 9.81])


def pend():
    return PendulumGravity(np.array([2.0, 1.0]), np.array([0.5, 0.3]), 9.81)


def traj(t):
    q = np.array([0.7 * math.sin(1.3 * t) + 0.2, 1.5 * math.cos(0.5 * t) - 0.4 * t])
    qd = np.array([0.91 * math.cos(1.3 * t), -0.75 * math.sin(0.5 * t) - 0.4])
    qdd = np.array([-1.183 * math.sin(1.3 * t), -0.375 * math.cos(0.5 * t)])
    return q, qd, qdd


def test_pendulum_tau_g_by_hand():
    g = pend()
    np.testing.assert_allclose(g.tau_g(np.array([0.0, math.pi / 2])), [0.0, 2.943], atol=1e-12)
    np.testing.assert_allclose(g.tau_g(np.array([math.pi / 6, -math.pi / 2])), [9.81 * 0.5, -2.943], rtol=1e-12)


def test_pendulum_derivatives_match_finite_differences():
    g, h = pend(), 1e-4
    for t in np.linspace(0.0, 6.0, 25):
        q, qd, qdd = traj(t)
        fd1 = (g.tau_g(traj(t + h)[0]) - g.tau_g(traj(t - h)[0])) / (2 * h)
        np.testing.assert_allclose(g.tau_g_dot(q, qd), fd1, rtol=1e-6, atol=1e-7)
        fd2 = (g.tau_g(traj(t + h)[0]) - 2 * g.tau_g(q) + g.tau_g(traj(t - h)[0])) / h**2
        np.testing.assert_allclose(g.tau_g_ddot(q, qd, qdd), fd2, rtol=1e-4, atol=1e-5)
        fd2b = (g.tau_g_dot(*traj(t + h)[:2]) - g.tau_g_dot(*traj(t - h)[:2])) / (2 * h)
        np.testing.assert_allclose(g.tau_g_ddot(q, qd, qdd), fd2b, rtol=1e-6, atol=1e-7)


def test_no_gravity_is_zero():
    g = NoGravity()
    q, qd, qdd = traj(0.3)
    for v in (g.tau_g(q), g.tau_g_dot(q, qd), g.tau_g_ddot(q, qd, qdd)):
        np.testing.assert_array_equal(v, [0.0, 0.0])


def test_make_gravity():
    assert isinstance(make_gravity(GravityParams.create()), NoGravity)
    g = make_gravity(GravityParams.create("pendulum", m=[2.0, 1.0], l=[0.5, 0.3], n=2))
    assert isinstance(g, PendulumGravity)
    np.testing.assert_allclose(g.tau_g(np.array([math.pi / 2, math.pi / 2])), MGL, rtol=1e-12)
    g0 = make_gravity(GravityParams.create("pendulum", m=1.0, l=1.0, g=0.0))
    assert g0.tau_g(np.array([1.0]))[0] == 0.0


def test_gravity_feedforward_reaches_sea_tc_df_output():
    # (10): tau_m = tau_j + B qddot + B K_j^-1 tau_g'' + B u  -- with u = 0 (no error) and the
    # link at rest but accelerating, tau_m - tau_j - B qddot = B/K_j * mgl (cos q qddot - sin q qdot^2)
    from svea_control.core import ActuatorParams, JointEstimate, TorqueGains, TorqueLoopInput
    from svea_control.core.torque import SeaTcDf
    act = ActuatorParams.create(B=1.62, K_j=400.0)
    g = PendulumGravity(np.array([2.0]), np.array([0.5]), 9.81)
    q, qd, qdd, tj = 0.3, 0.7, -1.1, 4.0
    est = JointEstimate(*(np.array([v]) for v in (q, qd, qdd, 0.0, 0.0, tj, 0.0)))
    inp = TorqueLoopInput(est, np.array([tj]), np.array([0.0]))
    for ff, want in ((True, 1.62 / 400 * 9.81 * (math.cos(q) * qdd - math.sin(q) * qd**2)), (False, 0.0)):
        c = SeaTcDf(act, TorqueGains.create("sea_tc_df", L_d=1.0, L_p=10.0, L_i=10.0, gravity_ff=ff), g)
        assert c.output(c.x, inp)[0] - tj - 1.62 * qdd == pytest.approx(want, rel=1e-12, abs=1e-15)
