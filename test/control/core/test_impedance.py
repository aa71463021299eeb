"""Impedance law (6): tau_d = K_p (q_d - q) - K_d qdot + tau_g(q)."""

import math

import numpy as np
import pytest

from svea_control.core import ImpedanceController, ImpedanceGains, NoGravity, PendulumGravity

KP, KD = [100.0, 50.0], [20.0, 5.0]
M, L, G = [2.0, 1.0], [0.5, 0.3], 9.81


def test_tau_d_by_hand():
    imp = ImpedanceController(ImpedanceGains.create(KP, KD), PendulumGravity(np.array(M), np.array(L), G))
    q, qdot, q_d = np.array([0.1, -0.2]), np.array([0.5, 1.0]), np.array([0.3, 0.0])
    # joint 0: 100*(0.3-0.1) - 20*0.5 + 2*0.5*9.81*sin(0.1)
    # joint 1: 50*(0-(-0.2)) - 5*1.0 + 1*0.3*9.81*sin(-0.2)
    want = [20.0 - 10.0 + 9.81 * math.sin(0.1), 10.0 - 5.0 + 2.943 * math.sin(-0.2)]
    np.testing.assert_allclose(imp.tau_d(q, qdot, q_d), want, rtol=1e-12)
    np.testing.assert_allclose(imp.tau_d(q, qdot, q_d), [10.979366, 4.415317], atol=1e-6)
    np.testing.assert_allclose(imp.tau_pd(q, qdot, q_d), [10.0, 5.0], rtol=1e-12)


def test_tau_d_without_gravity_is_pd():
    imp = ImpedanceController(ImpedanceGains.create(100.0, 20.0))
    assert imp.tau_d(np.array([0.0]), np.array([0.0]), np.array([-0.2]))[0] == pytest.approx(-20.0)
    assert imp.tau_d(np.array([-0.2]), np.array([0.0]), np.array([-0.2]))[0] == 0.0   # equilibrium q = q_d
    assert imp.tau_d(np.array([0.0]), np.array([1.5]), np.array([0.0]))[0] == pytest.approx(-30.0)


def test_tau_d_dot_matches_finite_difference():
    imp = ImpedanceController(ImpedanceGains.create(KP, KD), PendulumGravity(np.array(M), np.array(L), G))
    q_d = np.array([0.4, -0.1])

    def traj(t):
        return (np.array([0.3 * math.sin(2 * t) + 0.1 * t**2, 0.8 * math.cos(3 * t)]),
                np.array([0.6 * math.cos(2 * t) + 0.2 * t, -2.4 * math.sin(3 * t)]),
                np.array([-1.2 * math.sin(2 * t) + 0.2, -7.2 * math.cos(3 * t)]))

    h = 1e-5
    for t in np.linspace(0.0, 3.0, 13):
        q, qd, qdd = traj(t)
        fd = (imp.tau_d(*traj(t + h)[:2], q_d) - imp.tau_d(*traj(t - h)[:2], q_d)) / (2 * h)
        np.testing.assert_allclose(imp.tau_d_dot(q, qd, qdd), fd, rtol=1e-6, atol=1e-6)


def test_set_gains():
    imp = ImpedanceController(ImpedanceGains.create(100.0, 20.0), NoGravity())
    imp.set_gains(ImpedanceGains.create(50.0, 5.0))
    assert imp.tau_pd(np.array([0.1]), np.array([1.0]), np.array([0.0]))[0] == pytest.approx(-5.0 - 5.0)
    with pytest.raises(ValueError):
        imp.set_gains(ImpedanceGains.create([1.0, 2.0], [1.0, 2.0]))
