"""The scalar chain (one joint, in floats) against the array chain: the same law code
and the same IEEE operations, so the same commands bit for bit, through saturation,
anti-windup, a bumpless gain change, a cut-off change that splits the signal chain,
disable / enable, the observer's damp reaction and gravity feed-forward."""

import dataclasses
import math

import numpy as np
import pytest

from svea_control.core import ImpedanceController, SignalChainParams
from svea_control.core.config import load_controller, load_system, resolve_config
from svea_control.core.gravity import PendulumGravity
from svea_control.core.observer import ObserverParams, PassivityObserver
from svea_control.core.torque import make_torque_controller
from svea_control.runtime import ControllerChain, ImpedanceStage, JointReading, TorqueStage, Tuning
from svea_control.runtime.stages import ExternalTauD

CASES = [("table2_svea", "sim_svea_tc_df"), ("table2_sea", "sim_sea_tc_df_kd20"),
         ("table2_svea", "svea_tc_vs"), ("table2_sea", "sea_tc_vs")]


def _run(system, controller, scalar, gravity):
    s = load_system(resolve_config(system, "systems"))
    c = load_controller(resolve_config(controller, "controllers"), s.actuator)
    act = dataclasses.replace(s.actuator, tau_m_max=np.array([8.0]))   # saturates on the step
    grav = PendulumGravity(np.array([1.0]), np.array([0.2])) if gravity else None
    obs = PassivityObserver(1, c.signal.dt, ObserverParams(reaction="damp", tol_abs=1e-4), grav)
    tq = TorqueStage(make_torque_controller(act, c.torque, grav), c.signal.dt, observer=obs)
    imp = ImpedanceStage(ImpedanceController(c.impedance, grav))
    q_d = lambda ns: np.array([0.3 if ns > 50 * 333333 else 0.0])   # noqa: E731
    chain = ControllerChain(imp, c.signal, tq, c.signal, q_d, 1, scalar=scalar)
    assert chain.scalar is scalar
    rng = np.random.default_rng(7)
    out = []
    for k in range(900):
        if k == 300:
            tq.tuning.offer(Tuning(gains=dataclasses.replace(c.torque, L_p=1.5 * c.torque.L_p)))
        if k == 450:
            imp.tuning.offer(Tuning(signal=dataclasses.replace(c.signal, fc_qdot=60.0)))
        if k == 600:
            tq.requests.enable(False)
        if k == 620:
            tq.requests.enable(True)
        q = 0.3 * (1.0 - np.exp(-k / 200.0)) + 1e-5 * rng.standard_normal()
        theta = q + 0.002 * np.sin(0.05 * k)
        r = JointReading(k, k * 333333, np.array([q]), np.zeros(1), np.array([20.0 * np.sin(0.03 * k)]),
                         np.array([theta]), np.zeros(1), np.zeros(1))
        o = chain.update(r)
        e = o.est
        out.append([o.tau_m[0], o.tau_d[0], o.tau_d_dot[0], *(float(np.asarray(getattr(e, f)).reshape(-1)[0])
                    for f in ("q", "qdot", "qddot", "theta", "thetadot", "tau_j", "tau_j_dot")),
                    obs.G[0], obs.excess[0], obs.alpha[0]])
        assert o.tau_m.shape == o.tau_d.shape == o.tau_d_dot.shape == (1,)
    return np.array(out), tq.ctrl.x, obs.events, tq.ctrl.saturated


@pytest.mark.parametrize("gravity", [False, True])
@pytest.mark.parametrize("system,controller", CASES)
def test_the_scalar_chain_commands_what_the_array_chain_commands(system, controller, gravity):
    a, xa, ev_a, _ = _run(system, controller, False, gravity)
    s, xs, ev_s, _ = _run(system, controller, True, gravity)
    assert np.isfinite(a).all() and np.ptp(a[:, 0]) > 0.0
    assert (np.abs(a[:, 0]) == 8.0).any()          # the saturation was reached
    np.testing.assert_array_equal(s, a)
    np.testing.assert_array_equal(xs, xa)
    assert xs.shape == xa.shape and xs.shape[1] == 1
    assert ev_s == ev_a


def test_the_scalar_split_chain_commands_what_the_array_split_chain_commands():
    s = load_system(resolve_config("table2_svea", "systems"))
    c = load_controller(resolve_config("sim_svea_tc_df", "controllers"), s.actuator)
    res = []
    for scalar in (False, True):
        ext = ExternalTauD(1, 3000.0, 3)
        tq = TorqueStage(make_torque_controller(s.actuator, c.torque), c.signal.dt,
                         observer=PassivityObserver(1, c.signal.dt))
        chain = ControllerChain(ext, None, tq, c.signal, None, 1, scalar=scalar)
        taus = []
        for k in range(300):
            ns = k * 333333
            if k % 2 == 0:
                ext.offer(ns, np.array([5.0 * np.sin(0.02 * k)]), np.array([0.1 * k]), np.array([0.1]))
            r = JointReading(k, ns, np.array([0.001 * k]), np.zeros(1), np.array([0.0]), np.array([0.001 * k]),
                             np.zeros(1), np.zeros(1))
            o = chain.update(r)
            taus.append(np.nan if o.tau_m is None else o.tau_m[0])
        res.append(np.array(taus))
    np.testing.assert_array_equal(res[0], res[1])
    assert np.isfinite(res[0]).sum() > 100


def test_a_scalar_chain_is_for_one_joint():
    s = load_system(resolve_config("table2_svea", "systems"))
    c = load_controller(resolve_config("sim_svea_tc_df", "controllers"), s.actuator)
    imp = ImpedanceStage(ImpedanceController(c.impedance))
    tq = TorqueStage(make_torque_controller(s.actuator, c.torque), c.signal.dt)
    with pytest.raises(ValueError, match="one joint"):
        ControllerChain(imp, c.signal, tq, c.signal, lambda ns: np.zeros(2), 2, scalar=True)
    assert not ControllerChain(imp, c.signal, tq, c.signal, lambda ns: np.zeros(1), 1, scalar=False).scalar


def test_the_observer_in_floats_equals_the_observer_on_arrays():
    # the balance, the stretch rule, the re-arming and the damp reaction, sample by sample
    rng = np.random.default_rng(11)
    for reaction in ("warn", "damp", "stop"):
        a = PassivityObserver(1, 1e-3, ObserverParams(reaction=reaction, tol_abs=1e-3))
        f = PassivityObserver(1, 1e-3, ObserverParams(reaction=reaction, tol_abs=1e-3))
        for k in range(2000):
            q, qdot, tau = rng.normal(0, 0.1), rng.normal(0, 1.0), rng.normal(0, 5.0)
            q_d, K_p = (0.1 if k < 1000 else -0.1), (100.0 if k < 1500 else 50.0)
            fa = a.observe(np.array([q]), np.array([qdot]), np.array([tau]), np.array([q_d]), np.array([K_p]))
            ff = f.observe(q, qdot, tau, q_d, K_p)
            assert fa == ff
            for name in ("G", "excess", "peak", "alpha"):
                assert getattr(f, name).tolist() == getattr(a, name).tolist(), (reaction, k, name)
            assert f.stop_requested == a.stop_requested
        assert f.events == a.events > 0
        assert f.energy_generated_J == a.energy_generated_J


def test_signal_chain_cutoffs_change_alike_in_floats():
    from svea_control.core.signals import SignalChain

    p = SignalChainParams(rate_hz=3000.0, fc_qdot=100.0, fc_qddot=30.0, fc_thetadot=80.0, fc_tau_j_dot=200.0,
                          encoder_resolution=4.8e-6, tau_j_resolution=0.01)
    arr, flt = SignalChain(p, 1), SignalChain(p, 1, scalar=True)
    qa = arr.measure(np.array([0.0]), np.array([0.0]), np.array([0.0]))
    arr.reset(*qa)
    flt.reset(0.0, 0.0, 0.0)
    for k in range(500):
        if k == 250:
            p2 = dataclasses.replace(p, fc_qdot=20.0, fc_tau_j_dot=None)
            arr.set_params(p2)
            flt.set_params(p2)
        raw = (0.01 * math.sin(0.01 * k), 0.011 * math.sin(0.01 * k), 3.0 * math.cos(0.02 * k))
        ea = arr.update(*arr.measure(*(np.array([v]) for v in raw)))
        ef = flt.update(*flt.measure(*raw))
        for name in ("q", "qdot", "qddot", "theta", "thetadot", "tau_j", "tau_j_dot"):
            vf = getattr(ef, name)
            assert type(vf) is float and vf == getattr(ea, name)[0], (k, name)
