"""Tuning rules (46)/(47) and Table III."""

import numpy as np
import pytest

from svea_control.core import ActuatorParams, ConfigError, gains_from_sigma


def act(K_j=400.0, D_j=10.0, n=None):
    return ActuatorParams.create(B=1.62, K_j=K_j, D_j=D_j, n=n)


@pytest.mark.parametrize("K_j", [400.0, 150.0])
@pytest.mark.parametrize("sigma,Ld_num,Lpi_num", [(11.4471, 131.0361, 1500.0), (10.0, 100.0, 1000.0)])
def test_sea_table_iii(K_j, sigma, Ld_num, Lpi_num):
    g = gains_from_sigma("sea_tc_df", act(K_j, 0.0), sigma)
    assert g.law == "sea_tc_df"
    assert g.L_d[0] == pytest.approx(Ld_num / K_j, rel=1e-4)
    assert g.L_p[0] == pytest.approx(Lpi_num / K_j, rel=1e-4)
    assert g.L_i[0] == pytest.approx(Lpi_num / K_j, rel=1e-4)
    assert g.sigma[0] == sigma


def test_sea_simulation_gains_sec_vb():
    # sigma = 21.5443: L_d = 464.2/K_j, L_p = L_i = 10000/K_j
    g = gains_from_sigma("sea_tc_df", act(400.0, 0.0), 21.5443)
    assert g.L_d[0] == pytest.approx(464.2 / 400.0, rel=1e-4)
    assert g.L_p[0] == pytest.approx(10000.0 / 400.0, rel=1e-4)
    # the paper's "L_d K_d = 9283.178" (K_d = 20) is sigma^2 K_d, i.e. K_j L_d K_d
    assert g.L_d[0] * 400.0 * 20.0 == pytest.approx(9283.178, rel=1e-4)


@pytest.mark.parametrize("D_j", [10.0, 4.0])
def test_svea_table_iii(D_j):
    g = gains_from_sigma("svea_tc_df", act(400.0, D_j), 21.5443)
    assert g.L_p[0] == pytest.approx(464.1589 / D_j, rel=1e-4)
    assert g.L_i[0] == pytest.approx(10000.0 / D_j, rel=1e-4)
    assert g.L_d[0] == 0.0 and g.P_w[0] == 0.0 and g.I_w[0] == 0.0


def test_svea_tc_vs_rule_gives_47_effective_gains():
    sigma, P_w = 12.0, 35.0
    g = gains_from_sigma("svea_tc_vs", act(), sigma, P_w=P_w)
    # (45): L_p' = L_p P_w, L_i' = L_p I_w must be the (47) gains sigma^2/D_j, sigma^3/D_j
    assert g.L_p[0] * g.P_w[0] == pytest.approx(sigma**2 / 10.0, rel=1e-12)
    assert g.L_p[0] * g.I_w[0] == pytest.approx(sigma**3 / 10.0, rel=1e-12)
    assert g.P_w[0] == P_w


def test_sea_tc_vs_rule_double_pole_with_ideal_servo():
    # ideal velocity servo thetadot = thetadot_d: s tau_j = K_j (L_p + L_i/s)(tau_d - tau_j)
    # -> s^2 + K_j L_p s + K_j L_i = (s + sigma)^2
    sigma, K_j = 17.0, 400.0
    g = gains_from_sigma("sea_tc_vs", act(K_j, 0.0), sigma, P_w=30.0, I_w=300.0)
    np.testing.assert_allclose(np.roots([1.0, K_j * g.L_p[0], K_j * g.L_i[0]]), [-sigma, -sigma], rtol=1e-6)


def test_vector_sigma_per_joint():
    a = ActuatorParams.create(B=[1.62, 1.0], K_j=[400.0, 200.0], D_j=[10.0, 5.0])
    g = gains_from_sigma("svea_tc_df", a, [21.5443, 8.0])
    np.testing.assert_allclose(g.L_p, [464.1569 / 10.0, 64.0 / 5.0], rtol=1e-5)
    np.testing.assert_allclose(g.L_i, [10000.0 / 10.0, 512.0 / 5.0], rtol=1e-4)


def test_options_forwarded():
    g = gains_from_sigma("svea_tc_df", act(), 10.0, load_comp=0.8, gravity_ff=False)
    assert g.load_comp == 0.8 and g.gravity_ff is False


@pytest.mark.parametrize("sigma", [0.0, -1.0, [10.0, 0.0], float("nan")])
@pytest.mark.parametrize("law", ["sea_tc_df", "svea_tc_df"])
def test_non_positive_sigma_rejected(law, sigma):
    a = act(n=2 if isinstance(sigma, list) else None)
    with pytest.raises(ConfigError) as ei:
        gains_from_sigma(law, a, sigma)
    assert "sigma" in str(ei.value)


@pytest.mark.parametrize("law,kw", [("svea_tc_df", {}), ("svea_tc_vs", {"P_w": 20.0})])
def test_svea_rules_reject_D_j_zero(law, kw):
    with pytest.raises(ConfigError) as ei:
        gains_from_sigma(law, act(400.0, 0.0), 10.0, **kw)
    assert "D_j" in str(ei.value)
    two = ActuatorParams.create(B=1.62, K_j=400.0, D_j=[10.0, 0.0])
    with pytest.raises(ConfigError) as ei:
        gains_from_sigma(law, two, 10.0, **kw)
    assert "D_j[1]" in str(ei.value)


def test_velocity_source_rules_need_servo_gains():
    with pytest.raises(ConfigError, match="P_w"):
        gains_from_sigma("svea_tc_vs", act(), 10.0)
    with pytest.raises(ConfigError, match="P_w"):
        gains_from_sigma("sea_tc_vs", act(400.0, 0.0), 10.0, P_w=10.0)
    with pytest.raises(ConfigError, match="P_w"):
        gains_from_sigma("svea_tc_vs", act(), 10.0, P_w=0.0)


def test_unknown_law():
    with pytest.raises(ConfigError, match="law"):
        gains_from_sigma("pid", act(), 10.0)
