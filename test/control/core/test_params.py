"""Validation of the typed parameter sets: bad input raises ConfigError naming it."""

import math

import numpy as np
import pytest

from svea_control.core import (ActuatorParams, ConfigError, GravityParams, ImpedanceGains, SignalChainParams,
                               TorqueGains)
from svea_control.core.params import as_joint_array, require_keys


def raises_naming(name, fn, *args, **kw):
    with pytest.raises(ConfigError) as ei:
        fn(*args, **kw)
    assert name in str(ei.value), str(ei.value)
    assert name in ei.value.name
    return ei.value


# -- ActuatorParams ------------------------------------------------------------------------

def test_actuator_broadcasts_and_copies():
    a = ActuatorParams.create(B=1.62, K_j=[400.0, 200.0], D_j=10.0)
    assert a.n == 2
    np.testing.assert_array_equal(a.B, [1.62, 1.62])
    np.testing.assert_array_equal(a.D_j, [10.0, 10.0])
    assert np.all(np.isinf(a.tau_m_max))
    assert not a.is_sea
    assert ActuatorParams.create(B=1.62, K_j=400.0).is_sea   # D_j defaults to 0: an SEA


@pytest.mark.parametrize("K_j", [-1.0, 0.0, [400.0, -1.0]])
def test_actuator_rejects_non_positive_stiffness(K_j):
    raises_naming("K_j", ActuatorParams.create, B=1.62, K_j=K_j)


def test_actuator_rejects_negative_stiffness_exact_name():
    err = raises_naming("K_j", ActuatorParams.create, B=1.62, K_j=-1)
    assert err.name == "actuator.K_j[0]"


@pytest.mark.parametrize("field,kw", [
    ("B", dict(B=0.0, K_j=400.0)),
    ("B", dict(B=-1.62, K_j=400.0)),
    ("D_j", dict(B=1.62, K_j=400.0, D_j=-0.1)),
    ("tau_m_max", dict(B=1.62, K_j=400.0, tau_m_max=0.0)),
    ("tau_m_max", dict(B=1.62, K_j=400.0, tau_m_max=-5.0)),
    ("tau_m_max", dict(B=1.62, K_j=400.0, tau_m_max=math.nan)),
    ("K_j", dict(B=1.62, K_j=[400.0, 300.0, 200.0], n=2)),
])
def test_actuator_rejects_bad_fields(field, kw):
    raises_naming(field, ActuatorParams.create, **kw)


@pytest.mark.parametrize("field", ["B", "K_j", "D_j"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_actuator_rejects_non_finite(field, bad):
    kw = dict(B=1.62, K_j=400.0, D_j=10.0)
    kw[field] = bad
    raises_naming(field, ActuatorParams.create, **kw)


def test_actuator_rejects_non_numeric_torque_limit():
    # every other field names itself when it is not a number; tau_m_max must too
    raises_naming("tau_m_max", ActuatorParams.create, B=1.62, K_j=400.0, tau_m_max="100Nm")


def test_as_joint_array_rejects_bool_and_strings():
    raises_naming("x", as_joint_array, "x", True)
    raises_naming("x", as_joint_array, "x", "abc")
    raises_naming("x", as_joint_array, "x", [[1.0, 2.0]])


# -- ImpedanceGains -------------------------------------------------------------------------

@pytest.mark.parametrize("kw,name", [
    (dict(K_p=0.0, K_d=20.0), "K_p"), (dict(K_p=100.0, K_d=0.0), "K_d"),
    (dict(K_p=-1.0, K_d=20.0), "K_p"), (dict(K_p=math.nan, K_d=20.0), "K_p"),
    (dict(K_p=100.0, K_d=math.nan), "K_d"),
])
def test_impedance_rejects_bad_gains(kw, name):
    raises_naming(name, ImpedanceGains.create, **kw)


# -- TorqueGains ------------------------------------------------------------------------------

def test_torque_gains_reject_over_compensation():
    raises_naming("load_comp", TorqueGains.create, "svea_tc_df", L_p=10.0, L_i=100.0, load_comp=1.01)
    raises_naming("load_comp", TorqueGains.create, "sea_tc_df", L_d=1.0, L_p=10.0, load_comp=2.0)
    raises_naming("load_comp", TorqueGains.create, "sea_tc_df", L_d=1.0, L_p=10.0, load_comp=-0.1)
    raises_naming("load_comp", TorqueGains.create, "sea_tc_df", L_d=1.0, L_p=10.0, load_comp=math.nan)
    # the bounds themselves are allowed
    assert TorqueGains.create("svea_tc_df", L_p=10.0, load_comp=1.0).load_comp == 1.0
    assert TorqueGains.create("svea_tc_df", L_p=10.0, load_comp=0.0).load_comp == 0.0


@pytest.mark.parametrize("law,kw,name", [
    ("svea_tc_df", dict(L_d=1.0, L_p=10.0), "L_d"),         # (18) has no D-term
    ("svea_tc_df", dict(L_p=10.0, P_w=5.0), "P_w"),
    ("sea_tc_df", dict(L_d=1.0, L_p=10.0, I_w=5.0), "I_w"),
    ("svea_tc_vs", dict(L_p=1.0, P_w=5.0, L_i=3.0), "L_i"),
    ("sea_tc_vs", dict(L_d=1.0, L_p=1.0, P_w=5.0), "L_d"),
])
def test_torque_gains_reject_gains_the_law_does_not_use(law, kw, name):
    raises_naming(name, TorqueGains.create, law, **kw)


@pytest.mark.parametrize("law,kw,name", [
    ("sea_tc_df", dict(L_d=0.0, L_p=10.0), "L_d"),          # Theorem 2 needs L_d > 0
    ("sea_tc_df", dict(L_d=1.0, L_p=0.0), "L_p"),
    ("svea_tc_df", dict(L_p=0.0, L_i=10.0), "L_p"),
    ("svea_tc_vs", dict(L_p=1.0, P_w=0.0), "P_w"),
    ("sea_tc_vs", dict(L_p=1.0, P_w=0.0), "P_w"),
    ("svea_tc_df", dict(L_p=10.0, L_i=-1.0), "L_i"),
    ("svea_tc_df", dict(L_p=math.nan), "L_p"),
])
def test_torque_gains_reject_missing_or_negative(law, kw, name):
    raises_naming(name, TorqueGains.create, law, **kw)


def test_torque_gains_reject_unknown_law_and_bad_flags():
    raises_naming("law", TorqueGains.create, "pid", L_p=1.0)
    raises_naming("gravity_ff", TorqueGains.create, "svea_tc_df", L_p=1.0, gravity_ff="yes")
    raises_naming("sigma", TorqueGains.create, "svea_tc_df", L_p=1.0, sigma=0.0)
    raises_naming("sigma", TorqueGains.create, "svea_tc_df", L_p=1.0, sigma=-3.0)


def test_torque_gains_as_dict_is_plain_python():
    d = TorqueGains.create("sea_tc_df", L_d=[1.0, 2.0], L_p=3.0, L_i=0.0).as_dict()
    assert d["L_d"] == [1.0, 2.0] and d["L_p"] == [3.0, 3.0] and d["law"] == "sea_tc_df"


# -- SignalChainParams / GravityParams / require_keys ------------------------------------------

@pytest.mark.parametrize("kw,name", [
    (dict(rate_hz=0.0), "rate_hz"), (dict(rate_hz=math.nan), "rate_hz"),
    (dict(encoder_resolution=-1e-6), "encoder_resolution"),
    (dict(encoder_resolution=math.nan), "encoder_resolution"),
    (dict(tau_j_resolution=math.nan), "tau_j_resolution"),
    (dict(fc_qdot=math.nan), "fc_qdot"), (dict(fc_qddot=0.0), "fc_qddot"),
    (dict(rate_hz=3000.0, fc_thetadot=1500.0), "fc_thetadot"),    # at Nyquist
    (dict(fc_tau_j_dot=-5.0), "fc_tau_j_dot"),
    (dict(delay_samples=2), "delay_samples"), (dict(delay_samples=True), "delay_samples"),
])
def test_signal_params_reject_bad(kw, name):
    raises_naming(name, SignalChainParams, **kw)


def test_signal_params_dt():
    assert SignalChainParams(rate_hz=3000.0).dt == pytest.approx(1 / 3000.0)


def test_gravity_params_validation():
    raises_naming("model", GravityParams.create, model="spring")
    raises_naming("m", GravityParams.create, model="pendulum", m=-1.0, l=1.0)
    raises_naming("m", GravityParams.create, model="pendulum", m=math.nan, l=1.0)
    raises_naming("g", GravityParams.create, model="pendulum", m=1.0, l=1.0, g=math.nan)


def test_require_keys_rejects_unknown():
    require_keys("torque", {"law": 1}, ("law", "sigma"))
    raises_naming("torque.sigmaa", require_keys, "torque", {"sigmaa": 1}, ("law", "sigma"))
