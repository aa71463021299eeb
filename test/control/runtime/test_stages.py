"""The controller stages: hand-over at a cycle boundary, enable/disable/reset requests,
safe output; the chain's shared signal front end."""

import numpy as np
import pytest

from svea_control.core import (ActuatorParams, ImpedanceController, ImpedanceGains, SignalChainParams,
                               TorqueGains, gains_from_sigma, make_torque_controller)
from svea_control.core.signals import JointEstimate, SignalChain
from svea_control.runtime import ControllerChain, ImpedanceStage, JointReading, TorqueStage, Tuning

ACT = ActuatorParams.create(B=1.62, K_j=1.0e4, D_j=10.0, tau_m_max=1e9)
DT = 1.0 / 3000.0


def svea_gains(sigma: float) -> TorqueGains:
    return gains_from_sigma("svea_tc_df", ACT, sigma)


def est(tau_j: float, qddot: float = 0.0) -> JointEstimate:
    z = np.zeros(1)
    return JointEstimate(z, z, np.array([qddot]), z, z, np.array([tau_j]), z)


def test_torque_gain_change_is_bumpless_at_the_boundary():
    stage = TorqueStage(make_torque_controller(ACT, svea_gains(10.0)), DT)
    e, td, tdd = est(1.0, 0.3), np.array([3.0]), np.zeros(1)
    for _ in range(50):
        stage.update(e, td, tdd)
    # the output this cycle under the old gains, computed by hand from (16)/(18)
    g, xi = stage.gains, stage.ctrl.x[0].copy()
    before = 1.0 + 1.62 * 0.3 + 1.62 * (g.L_p * (3.0 - 1.0) + g.L_i * xi)
    stage.tuning.offer(Tuning(gains=svea_gains(40.0)))
    assert stage.begin() is None
    tau = stage.update(e, td, tdd)
    assert stage.gains.L_p[0] == pytest.approx(svea_gains(40.0).L_p[0])
    np.testing.assert_allclose(tau, before, rtol=1e-12)


def test_disable_commands_zero_and_enable_resets_the_integrators():
    stage = TorqueStage(make_torque_controller(ACT, svea_gains(10.0)), DT)
    e, td = est(0.0), np.array([2.0])
    for _ in range(20):
        stage.update(e, td, np.zeros(1))
    assert stage.ctrl.x[0, 0] > 0.0
    stage.requests.enable(False)
    stage.begin()
    assert np.all(stage.update(e, td, np.zeros(1)) == 0.0)
    stage.requests.enable(True)
    stage.begin()
    assert stage.ctrl.x[0, 0] == 0.0


def test_nonfinite_output_is_counted_and_zero_commanded():
    stage = TorqueStage(make_torque_controller(ACT, svea_gains(10.0)), DT)
    tau = stage.update(est(float("nan")), np.array([1.0]), np.zeros(1))
    assert np.all(tau == 0.0) and stage.counts["nonfinite_output"] == 1


def test_impedance_disabled_outputs_zero():
    st = ImpedanceStage(ImpedanceController(ImpedanceGains.create(100.0, 20.0)))
    e = JointEstimate(np.array([0.1]), np.array([0.5]), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1),
                      np.zeros(1))
    tau_d, _ = st.update(e, np.array([0.2]))
    assert tau_d[0] == pytest.approx(100.0 * 0.1 - 20.0 * 0.5)   # (6)
    st.requests.enable(False)
    st.begin()
    assert st.update(e, np.array([0.2]))[0][0] == 0.0


def _reading(k, q, tau_j):
    z = np.zeros(1)
    return JointReading(k, k * 333333, np.array([q]), z, np.array([tau_j]), np.array([q + tau_j / 1e4]), z, z)


def _chain(imp_signal, tq_signal):
    imp = ImpedanceStage(ImpedanceController(ImpedanceGains.create(100.0, 20.0)))
    tq = TorqueStage(make_torque_controller(ACT, svea_gains(10.0)), DT)
    return ControllerChain(imp, imp_signal, tq, tq_signal, lambda ns: np.array([0.1]), 1)


def test_chain_shares_one_signal_chain_and_matches_two_separate_ones():
    sp = SignalChainParams(rate_hz=3000.0, fc_qdot=200.0, fc_qddot=100.0, fc_tau_j_dot=300.0)
    chain = _chain(sp, sp)
    assert chain.shared
    ref_imp, ref_tq = SignalChain(sp, 1), SignalChain(sp, 1)   # what two nodes compute on their own
    law = ImpedanceController(ImpedanceGains.create(100.0, 20.0))
    qs = 0.01 * np.sin(np.arange(200) * 0.05)
    for k, q in enumerate(qs):
        r = _reading(k, q, 5.0 * q)
        out = chain.update(r)
        if k == 0:
            ref_imp.reset(r.q, r.theta, r.tau_j)
            ref_tq.reset(r.q, r.theta, r.tau_j)
        ei = ref_imp.update(r.q, np.zeros(1), r.tau_j)
        ref_tq.update(r.q, r.theta, r.tau_j)
        np.testing.assert_array_equal(out.tau_d, law.tau_d(ei.q, ei.qdot, np.array([0.1])))


def test_chain_splits_bumplessly_when_the_impedance_filter_changes():
    sp = SignalChainParams(rate_hz=3000.0, fc_qdot=200.0, fc_qddot=100.0)
    chain = _chain(sp, sp)
    outs = []
    for k in range(300):
        q = 0.001 * k   # a ramp: qdot settles at 3 rad/s whatever the cut-off
        if k == 150:
            chain.impedance.tuning.offer(Tuning(signal=SignalChainParams(rate_hz=3000.0, fc_qdot=50.0,
                                                                         fc_qddot=100.0)))
        outs.append(chain.update(_reading(k, q, 0.0)))
    assert not chain.shared
    assert chain.front.params.fc_qdot == 200.0 and chain.front_imp.params.fc_qdot == 50.0
    tau_d = np.array([o.tau_d[0] for o in outs])
    # on a settled ramp the split changes nothing: no jump at the boundary
    assert abs(tau_d[150] - tau_d[149]) < 1.01 * abs(tau_d[149] - tau_d[148])


@pytest.mark.parametrize("system,controller", [("table2_svea", "sim_svea_tc_df"), ("table2_sea", "sim_sea_tc_df_kd20"),
                                               ("table2_svea", "svea_tc_vs"), ("table2_sea", "sea_tc_vs")])
def test_a_law_reads_no_signal_it_does_not_declare(system, controller):
    # The chain computes only the optional signals a law declares; the commands must be
    # those of a chain that computes every signal, bit for bit.
    from svea_control.core.config import load_controller, load_system, resolve_config
    from svea_control.runtime import SignalFrontEnd

    s = load_system(resolve_config(system, "systems"))
    c = load_controller(resolve_config(controller, "controllers"), s.actuator)
    outs = []
    for full in (False, True):
        imp = ImpedanceStage(ImpedanceController(c.impedance))
        tq = TorqueStage(make_torque_controller(s.actuator, c.torque), c.signal.dt)
        chain = ControllerChain(imp, c.signal, tq, c.signal, lambda ns: np.array([0.05]), 1)
        if full:
            chain.front = SignalFrontEnd(c.signal, 1, scalar=chain.scalar)
        rng = np.random.default_rng(3)
        taus = []
        for k in range(400):
            q = 0.02 * np.sin(0.01 * k) + 1e-5 * rng.standard_normal()
            r = JointReading(k, k * 333333, np.array([q]), np.zeros(1), np.array([3.0 * q]),
                             np.array([q + 1e-4 * np.cos(0.02 * k)]), np.zeros(1), np.zeros(1))
            taus.append(chain.update(r).tau_m[0])
        outs.append(np.array(taus))
    np.testing.assert_array_equal(outs[0], outs[1])
    assert np.ptp(outs[0]) > 0.0


def test_unknown_optional_signal_is_refused():
    from svea_control.core.signals import SignalChain
    with pytest.raises(ValueError, match="qdot"):
        SignalChain(SignalChainParams(), 1, ("qdot",))


def test_external_tau_d_is_used_only_while_young_enough():
    from svea_control.runtime import ExternalTauD
    ext = ExternalTauD(1, 1000.0, max_age=2)
    assert ext.at(0) is None and ext.counts["tau_d_missing"] == 1
    ext.offer(1_000_000, np.array([1.0]), np.zeros(1), np.zeros(1))   # answers the state of cycle 1
    ext.offer(0, np.array([9.0]), np.zeros(1), np.zeros(1))           # older: ignored
    assert ext.at(1_000_000)[0][0] == 1.0                               # age 0
    assert ext.at(3_000_000)[0][0] == 1.0                               # age 2: still used
    assert ext.at(4_000_000) is None and ext.counts["tau_d_too_old"] == 1
    assert ext.at(500_000) is None                                      # a tau_d from the future
    assert ext.age_p99() == 3.0   # 2 used of 4 counted: the too-old bin dominates the tail



def test_the_tau_d_age_rule_judges_without_counting():
    from svea_control.runtime import ExternalTauD
    ext = ExternalTauD(1, 1000.0, max_age=2)
    assert ext.judge(0) == ("missing", 0)
    ext.offer(1_000_000, np.array([1.0]), np.zeros(1), np.zeros(1))
    assert ext.judge(500_000) == ("ahead", 0)
    assert ext.judge(3_000_000) == ("used", 2) and ext.judge(4_000_000) == ("too_old", 3)
    assert ext.counts == {"tau_d_used": 0, "tau_d_too_old": 0, "tau_d_missing": 0, "tau_d_ahead": 0}
    ext.at(3_000_000)
    assert ext.counts["tau_d_used"] == 1 and ext.ages[2] == 1


def test_an_impedance_only_chain_gives_6_and_no_command():
    """The impedance node's own cycle: a link held 0.05 rad below q_d at rest gives
    tau_d = K_p (q_d - q) by (6) (no gravity, zero velocity), and no motor command."""
    imp = ImpedanceStage(ImpedanceController(ImpedanceGains.create(100.0, 20.0)))
    sp = SignalChainParams(rate_hz=1000.0)
    chain = ControllerChain(imp, sp, None, None, lambda ns: np.array([0.3]), 1)
    z = np.zeros(1)
    for k in range(5):
        out = chain.update(JointReading(k, k * 1_000_000, np.array([0.25]), z, z, z, z, z))
    assert out.tau_m is None
    np.testing.assert_allclose(out.tau_d, [100.0 * 0.05], rtol=1e-12)
    np.testing.assert_allclose(out.tau_d_dot, [0.0], atol=1e-12)
    with pytest.raises(ValueError, match="impedance-only chain"):
        ControllerChain(imp, None, None, None, None, 1)


def test_clearing_the_external_tau_d_takes_a_restarted_joints_smaller_stamps():
    from svea_control.runtime import ExternalTauD
    ext = ExternalTauD(1, 1000.0, max_age=2)
    ext.offer(9_000_000, np.array([1.0]), np.zeros(1), np.zeros(1))
    ext.offer(1_000_000, np.array([2.0]), np.zeros(1), np.zeros(1))   # older: ignored
    assert ext.judge(1_000_000) == ("ahead", 0)
    ext.clear()                                                          # the joint restarted
    ext.offer(1_000_000, np.array([2.0]), np.zeros(1), np.zeros(1))
    assert ext.judge(1_000_000) == ("used", 0) and ext.at(1_000_000)[0][0] == 2.0
