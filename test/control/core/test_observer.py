"""The online passivity observer against hand-derived energy balances: an ideal
impedance (dG/dt = -K_d qdot^2), a negative damper (creates int c qdot^2 dt), the motor
winding up its spring with the link clamped, gravity, stretches, and the reactions."""

import math

import numpy as np
import pytest

from svea_control.core import ConfigError, PendulumGravity
from svea_control.core.observer import ObserverParams, PassivityObserver

DT = 1.0 / 3000.0
M, K_P, K_D = 1.0, 100.0, 20.0


def run_link(tau_fn, q0=0.2, q_d=0.0, seconds=2.0, obs=None, K_p=K_P, tau_g=lambda q: 0.0):
    """Link M qddot + tau_g = tau_j(q, qdot), integrated finely (RK4 at DT/10); the observer fed at DT."""
    obs = obs or PassivityObserver(1, DT)
    x = np.array([q0, 0.0])
    f = lambda x: np.array([x[1], (tau_fn(x[0], x[1]) - tau_g(x[0])) / M])
    h = DT / 10
    trace = []
    for k in range(int(seconds / DT)):
        q, qd = x
        obs.observe(np.array([q]), np.array([qd]), np.array([tau_fn(q, qd)]), np.array([q_d]), np.array([K_p]))
        trace.append((k * DT, q, qd, float(obs.excess[0])))
        for _ in range(10):
            k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return obs, np.array(trace)


def test_ideal_impedance_creates_nothing():
    obs, tr = run_link(lambda q, qd: K_P * (0.0 - q) - K_D * qd)
    assert obs.events == 0
    assert obs.energy_generated_J < 1e-6           # trapezoid error only
    # dG/dt = -K_d qdot^2: G fell by the dissipated energy, all of the initial spring energy
    assert obs.G[0] == pytest.approx(0.0, abs=1e-3)


def test_a_negative_damper_creates_its_energy_and_fires_once():
    c = 2.0   # tau = K_p (q_d - q) + c qdot: an active element
    obs, tr = run_link(lambda q, qd: K_P * (0.0 - q) + c * qd, seconds=1.0)
    t, qd = tr[:, 0], tr[:, 2]
    created = np.concatenate([[0.0], np.cumsum(0.5 * (c * qd[1:] ** 2 + c * qd[:-1] ** 2) * np.diff(t))])
    # G rises monotonically by int c qdot^2: the excess is that integral
    assert tr[-1, 3] == pytest.approx(created[-1], rel=1e-3)
    assert obs.events == 1                          # crossed 0.02 J + 0.5 % of S_vs(0) once, not re-armed
    assert obs.energy_generated_J == pytest.approx(created[-1], rel=1e-3)


def test_the_motor_winding_up_its_own_spring_is_not_counted():
    # link clamped, the motor builds up 20 Nm in the joint spring: no work at the port, no
    # excess (the spring energy 1/2 tau_j^2 / K_j = 0.5 J at K_j = 400 is the motor's work)
    obs = PassivityObserver(1, DT)
    for k in range(3000):
        tau = np.array([20.0 * min(1.0, k / 1500)])
        obs.observe(np.zeros(1), np.zeros(1), tau, np.zeros(1), np.array([K_P]))
    assert obs.events == 0 and obs.energy_generated_J == 0.0


def test_gravity_is_taken_off_the_port():
    grav = PendulumGravity(np.array([2.0]), np.array([0.5]))
    obs = PassivityObserver(1, DT, gravity=grav)
    g = lambda q: float(grav.tau_g(np.array([q]))[0])
    # M qddot + tau_g = tau_j with tau_j = tau_g + PD (the feed-forward of (6)): the port sees the PD only
    obs, tr = run_link(lambda q, qd: g(q) + K_P * (0.0 - q) - K_D * qd, q0=0.5, obs=obs, tau_g=g)
    assert obs.events == 0 and obs.energy_generated_J < 1e-6
    # started below the set-point the link rises: without taking tau_g off, the potential it
    # gains would count as work of the port; with it the balance is that of the PD alone
    up, _ = run_link(lambda q, qd: g(q) + K_P * (0.5 - q) - K_D * qd, q0=0.0, q_d=0.5,
                     obs=PassivityObserver(1, DT, gravity=grav), tau_g=g)
    assert up.events == 0 and up.energy_generated_J < 1e-6


def test_a_new_set_point_starts_a_new_stretch():
    obs = PassivityObserver(1, DT)
    one = np.array([1.0])
    obs.observe(np.zeros(1), one, 10.0 * one, np.zeros(1), np.zeros(1))
    obs.observe(0.01 * one, one, 10.0 * one, np.zeros(1), np.zeros(1))
    assert obs.excess[0] == pytest.approx(0.1)                         # 10 Nm over 0.01 rad
    obs.observe(0.02 * one, one, 10.0 * one, one, K_P * one)          # q_d stepped: the balance starts over
    assert obs.excess[0] == 0.0 and obs.G[0] == pytest.approx(0.5 * K_P * 0.98**2)


def test_damp_dissipates_the_excess_above_tolerance_within_one_period_bounded():
    p = ObserverParams(reaction="damp", tol_abs=0.0, tol_rel=0.0, damp_max=50.0)
    obs = PassivityObserver(1, DT, p)
    one, dq = np.array([1.0]), 0.1 * DT
    obs.observe(np.zeros(1), 0.1 * one, np.zeros(1), np.zeros(1), np.zeros(1))
    obs.observe(dq * one, 0.1 * one, 3.0 * one, np.zeros(1), np.zeros(1))
    excess = 0.5 * 3.0 * dq
    assert obs.excess[0] == pytest.approx(excess)
    assert obs.alpha[0] == pytest.approx(excess / (0.1**2 * DT))     # alpha qdot^2 T = the excess
    d, d_dot = obs.damping(0.1 * one, 2.0 * one)
    assert d[0] == pytest.approx(-obs.alpha[0] * 0.1) and d_dot[0] == pytest.approx(-obs.alpha[0] * 2.0)
    obs.observe(2 * dq * one, 0.1 * one, 300.0 * one, np.zeros(1), np.zeros(1))
    assert obs.alpha[0] == 50.0                                         # bounded by damp_max


def test_stop_requests_safe_torque_off_at_the_event():
    obs = PassivityObserver(1, DT, ObserverParams(reaction="stop", tol_abs=1e-3))
    one = np.array([1.0])
    for k in range(3):
        obs.observe(k * DT * one, one, 10.0 * one, np.zeros(1), np.zeros(1))
    assert obs.events == 1 and obs.stop_requested


@pytest.mark.parametrize("kw,name", [({"reaction": "explode"}, "passivity_reaction"),
                                     ({"tol_abs": -1.0}, "tol_abs"), ({"damp_max": math.nan}, "damp_max")])
def test_bad_observer_parameters_are_named(kw, name):
    with pytest.raises(ConfigError) as e:
        ObserverParams(**kw)
    assert e.value.name == name
