"""YAML config loading: every section rejects NaN, bad ranges, unknown keys, and
inconsistent choices with a ConfigError that names the parameter."""

import textwrap

import numpy as np
import pytest

from svea_control.core import ActuatorParams, ConfigError
from svea_control.core.config import (controller_from_dict, load_controller, load_system, system_from_dict)
from svea_control.core.signals import ARCSEC

SVEA = ActuatorParams.create(B=1.62, K_j=400.0, D_j=10.0)
SEA = ActuatorParams.create(B=1.62, K_j=400.0, D_j=0.0)

SYSTEM = """\
joints: 1
actuator:
  B: 1.62
  K_j: {K_j}
  D_j: {D_j}
  tau_m_max: {tau_m_max}
gravity:
  model: none
"""

CONTROLLER = """\
impedance:
  K_p: {K_p}
  K_d: 20.0
torque:
  law: svea_tc_df
  {torque}
signal:
  rate_hz: {rate_hz}
  fc_qdot: {fc_qdot}
"""


def write(tmp_path, text, name="cfg.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def system_text(**kw):
    d = dict(K_j=400.0, D_j=10.0, tau_m_max=100.0)
    d.update(kw)
    return SYSTEM.format(**d)


def controller_text(**kw):
    d = dict(K_p=100.0, torque="sigma: 21.5443", rate_hz=3000.0, fc_qdot=200.0)
    d.update(kw)
    return CONTROLLER.format(**d)


def expect(name, fn, *args):
    with pytest.raises(ConfigError) as ei:
        fn(*args)
    assert name in str(ei.value), str(ei.value)
    return ei.value


# -- good files -------------------------------------------------------------------------------

def test_load_good_files(tmp_path):
    sys_cfg = load_system(write(tmp_path, system_text(), "sys.yaml"))
    assert sys_cfg.n == 1
    np.testing.assert_array_equal(sys_cfg.actuator.K_j, [400.0])
    np.testing.assert_array_equal(sys_cfg.actuator.tau_m_max, [100.0])
    ctl = load_controller(write(tmp_path, controller_text()), sys_cfg.actuator)
    # (47): L_p = sigma^2 / D_j, L_i = sigma^3 / D_j
    assert ctl.torque.L_p[0] == pytest.approx(464.1589 / 10.0, rel=1e-4)
    assert ctl.torque.L_i[0] == pytest.approx(10000.0 / 10.0, rel=1e-4)
    assert ctl.signal.fc_qdot == 200.0 and ctl.signal.rate_hz == 3000.0


def test_encoder_resolution_arcsec(tmp_path):
    p = write(tmp_path, "impedance: {K_p: 100, K_d: 20}\ntorque: {law: svea_tc_df, sigma: 10}\n"
                        "signal: {encoder_resolution_arcsec: 1}\n")
    assert load_controller(p, SVEA).signal.encoder_resolution == pytest.approx(np.pi / 180 / 3600, rel=1e-15)
    assert ARCSEC == pytest.approx(4.84813681109536e-06, rel=1e-12)


# -- negative stiffness, NaN in every section ---------------------------------------------------

def test_negative_stiffness_in_yaml(tmp_path):
    err = expect("K_j", load_system, write(tmp_path, system_text(K_j=-1)))
    assert "cfg.yaml" in str(err)     # the file is named too


@pytest.mark.parametrize("field", ["K_j", "D_j", "tau_m_max"])
def test_nan_in_actuator_section(tmp_path, field):
    expect(field, load_system, write(tmp_path, system_text(**{field: ".nan"})))


def test_nan_in_actuator_B(tmp_path):
    expect("actuator.B", load_system, write(tmp_path, system_text().replace("B: 1.62", "B: .nan")))


def test_nan_in_gravity_section(tmp_path):
    text = system_text().replace("model: none", "model: pendulum\n  m: .nan\n  l: 0.5")
    expect("gravity.m", load_system, write(tmp_path, text))


def test_nan_in_impedance_section(tmp_path):
    expect("K_p", load_controller, write(tmp_path, controller_text(K_p=".nan")), SVEA)
    text = controller_text().replace("K_d: 20.0", "K_d: .nan")
    expect("K_d", load_controller, write(tmp_path, text), SVEA)


@pytest.mark.parametrize("torque,name", [
    ("sigma: .nan", "sigma"),
    ("L_p: .nan", "L_p"),
    ("L_p: 10.0\n  L_i: .nan", "L_i"),
    ("sigma: 10.0\n  load_comp: .nan", "load_comp"),
])
def test_nan_in_torque_section(tmp_path, torque, name):
    expect(name, load_controller, write(tmp_path, controller_text(torque=torque)), SVEA)


@pytest.mark.parametrize("kw,name", [
    (dict(rate_hz=".nan"), "rate_hz"),
    (dict(fc_qdot=".nan"), "fc_qdot"),
])
def test_nan_in_signal_section(tmp_path, kw, name):
    expect(name, load_controller, write(tmp_path, controller_text(**kw)), SVEA)


def test_nan_encoder_resolution(tmp_path):
    text = controller_text() + "  encoder_resolution_arcsec: .nan\n"
    expect("encoder_resolution", load_controller, write(tmp_path, text), SVEA)


# -- D_j = 0 with an SvEA law, sigma <= 0, load_comp > 1, unknown keys, sigma + L --------------

@pytest.mark.parametrize("torque", [
    {"law": "svea_tc_df", "L_p": 10.0, "L_i": 100.0},
    {"law": "svea_tc_df", "sigma": 10.0},
    {"law": "svea_tc_vs", "L_p": 0.5, "P_w": 20.0, "I_w": 100.0},
    {"law": "svea_tc_vs", "sigma": 10.0, "P_w": 20.0},
])
def test_svea_law_on_sea_actuator(torque):
    expect("D_j", controller_from_dict, {"impedance": {"K_p": 100, "K_d": 20}, "torque": torque}, SEA)


def test_svea_law_on_actuator_with_one_sea_joint():
    # joint 1 is an SEA: (47) and the SvEA laws divide by D_j there
    act = ActuatorParams.create(B=1.62, K_j=400.0, D_j=[10.0, 0.0])
    expect("D_j", controller_from_dict,
           {"impedance": {"K_p": 100, "K_d": 20}, "torque": {"law": "svea_tc_df", "L_p": 10.0, "L_i": 100.0}}, act)


@pytest.mark.parametrize("sigma", [0, -1.0, -21.5])
def test_non_positive_sigma(tmp_path, sigma):
    expect("sigma", load_controller, write(tmp_path, controller_text(torque=f"sigma: {sigma}")), SVEA)


def test_load_comp_above_one_rejected(tmp_path):
    expect("load_comp", load_controller,
           write(tmp_path, controller_text(torque="sigma: 10.0\n  load_comp: 1.5")), SVEA)
    expect("load_comp", load_controller,
           write(tmp_path, controller_text(torque="L_p: 10.0\n  L_i: 5.0\n  load_comp: 1.0001")), SVEA)


def test_unknown_keys_rejected(tmp_path):
    expect("sigmaa", load_controller, write(tmp_path, controller_text(torque="sigmaa: 10.0")), SVEA)
    expect("K_jj", load_system, write(tmp_path, system_text().replace("K_j: 400.0", "K_jj: 400.0")))
    expect("bogus", load_controller, write(tmp_path, controller_text() + "bogus: 1\n"), SVEA)
    expect("fc_qdott", load_controller, write(tmp_path, controller_text().replace("fc_qdot", "fc_qdott")), SVEA)


def test_explicit_gains_plus_sigma_rejected(tmp_path):
    for extra in ("L_p: 10.0", "L_i: 5.0", "L_d: 0.1"):
        expect("sigma", load_controller, write(tmp_path, controller_text(torque=f"sigma: 10.0\n  {extra}")), SVEA)


def test_sigma_with_a_servo_gain_the_law_does_not_use_rejected():
    # explicit mode rejects P_w for svea_tc_df (is not used ... must be 0); sigma mode must not
    # silently drop it
    expect("P_w", controller_from_dict,
           {"impedance": {"K_p": 100, "K_d": 20}, "torque": {"law": "svea_tc_df", "sigma": 10.0, "P_w": 5.0}}, SVEA)


def test_missing_pieces():
    expect("law", controller_from_dict, {"impedance": {"K_p": 100, "K_d": 20}, "torque": {"sigma": 10}}, SVEA)
    expect("impedance", controller_from_dict, {"torque": {"law": "svea_tc_df", "sigma": 10}}, SVEA)
    expect("K_d", controller_from_dict,
           {"impedance": {"K_p": 100}, "torque": {"law": "svea_tc_df", "sigma": 10}}, SVEA)
    expect("K_j", system_from_dict, {"actuator": {"B": 1.62}})
    expect("P_w", controller_from_dict,
           {"impedance": {"K_p": 100, "K_d": 20}, "torque": {"law": "svea_tc_vs", "sigma": 10}}, SVEA)


def test_missing_file_and_bad_yaml(tmp_path):
    expect("nope.yaml", load_system, tmp_path / "nope.yaml")
    expect("cfg.yaml", load_system, write(tmp_path, "actuator: [1, 2\n"))
    expect("cfg.yaml", load_system, write(tmp_path, "- 1\n- 2\n"))


def test_strings_are_not_numbers():
    from svea_control.core.params import as_joint_array
    for bad in ("400", ["400"], [1.0, "2"], b"1"):
        with pytest.raises(ConfigError, match="K_j"):
            as_joint_array("actuator.K_j", bad, 1)


def test_delay_samples_must_be_an_integer():
    from svea_control.core.config import signal_from_dict
    assert signal_from_dict({"rate_hz": 3000.0, "delay_samples": 1}).delay_samples == 1
    for bad in (1.0, True, 2, "1"):
        with pytest.raises(ConfigError, match="delay_samples"):
            signal_from_dict({"rate_hz": 3000.0, "delay_samples": bad})


def test_a_file_that_is_not_utf8_is_a_config_error(tmp_path):
    from svea_control.core.config import load_yaml
    p = tmp_path / "latin1.yaml"
    p.write_bytes("name: m\xf6tor\n".encode("latin-1"))
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_yaml(p)
