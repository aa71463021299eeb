"""Scenario files: the shipped main scenario, the semantics, and bad input.

Bad input must raise ConfigError naming the offending key (never a bare
TypeError/KeyError, never a silent fallback).
"""

import textwrap

import numpy as np
import pytest

from svea_control.core import ConfigError
from svea_sim.runner import load_setup
from svea_sim.scenario import load_scenario, scenario_from_dict

GOOD = {
    "name": "t",
    "duration": 5.0,
    "q0": 0.0,
    "q_d": [{"t": 0.0, "value": -0.2}, {"t": 3.0, "value": 0.2}],
    "tau_ext": [{"start": 1.0, "end": 2.0, "value": 10.0}],
}


def write(tmp_path, text, name="scn.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_main_scenario_is_sec_v_b(repo_root):
    sc = load_scenario(repo_root / "config" / "scenarios" / "main.yaml", 1)
    assert sc.duration == 12.0
    assert sc.q0[0] == 0.0
    # (i) q_d = -0.2 from the start, (iii) +0.2 later; (ii) a 10 Nm push in between
    assert sc.q_d(0.0)[0] == -0.2
    assert sc.q_d(5.999)[0] == -0.2 and sc.q_d(6.0)[0] == 0.2
    assert sc.last_step_time == 6.0
    assert sc.tau_ext(1.999)[0] == 0.0 and sc.tau_ext(2.0)[0] == 10.0
    assert sc.tau_ext(3.999)[0] == 10.0 and sc.tau_ext(4.0)[0] == 0.0


def test_semantics():
    d = dict(GOOD, q0=0.05, q_d=[{"t": 3.0, "value": 0.2}, {"t": 0.5, "value": -0.2}],
             tau_ext=[{"start": 1.0, "end": 2.0, "value": 10.0}, {"start": 1.5, "end": 2.5, "value": -4.0}])
    sc = scenario_from_dict(d, 1)
    assert sc.q_d(0.0)[0] == 0.05  # before the first step: q0
    assert sc.q_d(1.0)[0] == -0.2  # steps are sorted by time
    assert sc.q_d(4.0)[0] == 0.2
    assert sc.last_step_time == 3.0
    assert [sc.tau_ext(t)[0] for t in (0.5, 1.2, 1.7, 2.2, 2.7)] == [0.0, 10.0, 6.0, -4.0, 0.0]  # pulses add
    assert sc.with_duration(1.0).duration == 1.0 and sc.with_duration(1.0).q_d(4.0)[0] == 0.2


def test_per_joint_values():
    d = dict(GOOD, q0=[0.0, 0.1], q_d=[{"t": 0.0, "value": [0.1, -0.1]}],
             tau_ext=[{"start": 0.0, "end": 1.0, "value": 2.0}])
    sc = scenario_from_dict(d, 2)
    np.testing.assert_array_equal(sc.q_d(0.5), [0.1, -0.1])
    np.testing.assert_array_equal(sc.tau_ext(0.5), [2.0, 2.0])  # scalar broadcast
    with pytest.raises(ConfigError) as ei:
        scenario_from_dict(dict(GOOD, q0=[0.0, 0.1, 0.2]), 2)
    assert ei.value.name == "scenario.q0"


@pytest.mark.parametrize("patch, name", [
    ({"duration": -1.0}, "scenario.duration"),
    ({"duration": 0.0}, "scenario.duration"),
    ({"duration": float("nan")}, "scenario.duration"),
    ({"duration": "long"}, "scenario.duration"),
    ({"q_d": [{"t": -1.0, "value": 0.1}]}, "scenario.q_d[0].t"),
    ({"q_d": [{"t": 0.0, "value": 0.1}, {"t": float("nan"), "value": 0.1}]}, "scenario.q_d[1].t"),
    ({"q_d": [{"t": 0.0, "value": float("nan")}]}, "scenario.q_d[0].value"),
    ({"q_d": [{"t": 0.0, "value": 0.1, "when": 1}]}, "scenario.q_d[0].when"),
    ({"q_d": [0.1]}, "scenario.q_d[0]"),
    ({"tau_ext": [{"start": 2.0, "end": 1.0, "value": 1.0}]}, "scenario.tau_ext[0].end"),
    ({"tau_ext": [{"start": 2.0, "end": 2.0, "value": 1.0}]}, "scenario.tau_ext[0].end"),
    ({"tau_ext": [{"start": -1.0, "end": 1.0, "value": 1.0}]}, "scenario.tau_ext[0].start"),
    ({"tau_ext": [{"start": 0.0, "end": 1.0, "value": float("nan")}]}, "scenario.tau_ext[0].value"),
    ({"tau_ext": [{"start": 0.0, "end": 1.0, "value": float("inf")}]}, "scenario.tau_ext[0].value"),
    ({"q0": float("nan")}, "scenario.q0"),
    ({"durartion": 5.0}, "scenario.durartion"),
])
def test_bad_scenario_names_the_key(patch, name):
    with pytest.raises(ConfigError) as ei:
        scenario_from_dict(dict(GOOD, **patch), 1)
    assert ei.value.name.startswith(name), ei.value.name
    assert name in str(ei.value)


def test_missing_duration():
    d = dict(GOOD)
    del d["duration"]
    with pytest.raises(ConfigError) as ei:
        scenario_from_dict(d, 1)
    assert ei.value.name == "scenario.duration"


@pytest.mark.parametrize("key, value", [("q_d", 0.2), ("tau_ext", 10.0)])
def test_scalar_instead_of_list_is_a_config_error(key, value):
    """`q_d: 0.2` (a constant instead of a list of steps) or `tau_ext: 10` must be
    reported as a ConfigError naming the key, not crash with a TypeError."""
    with pytest.raises(ConfigError) as ei:
        scenario_from_dict(dict(GOOD, **{key: value}), 1)
    assert ei.value.name.startswith(f"scenario.{key}")


def test_yaml_file_errors_name_file_and_key(tmp_path):
    p = write(tmp_path, """
        duration: 5.0
        q_d:
          - {t: -0.5, value: 0.1}
        """, "neg.yaml")
    with pytest.raises(ConfigError) as ei:
        load_scenario(p, 1)
    assert "neg.yaml" in ei.value.name and "scenario.q_d[0].t" in ei.value.name

    p = write(tmp_path, """
        duration: 5.0
        tau_ext:
          - {start: 3.0, end: 2.0, value: 10.0}
        """, "pulse.yaml")
    with pytest.raises(ConfigError) as ei:
        load_scenario(p, 1)
    assert "scenario.tau_ext[0].end" in str(ei.value)

    p = write(tmp_path, """
        duration: 5.0
        q_d:
          - {t: 0.0, value: .nan}
        """, "nan.yaml")
    with pytest.raises(ConfigError) as ei:
        load_scenario(p, 1)
    assert "scenario.q_d[0].value" in str(ei.value)

    p = write(tmp_path, "duration: 5.0\nspeed: 3\n", "unknown.yaml")
    with pytest.raises(ConfigError) as ei:
        load_scenario(p, 1)
    assert "scenario.speed" in str(ei.value)

    with pytest.raises(ConfigError):
        load_scenario(tmp_path / "missing.yaml", 1)


# --------------------------------------------------------------------------------------
# the plant section of a system file, through the runner
# --------------------------------------------------------------------------------------

SYSTEM = """
    joints: 1
    actuator: {{B: 1.62, K_j: 400.0, D_j: 10.0, tau_m_max: 100.0}}
    gravity: {{model: none}}
    plant:
      {plant}
    """


def _system(tmp_path, plant_line, name="sys.yaml"):
    return write(tmp_path, SYSTEM.format(plant=plant_line), name)


def test_good_system_file_builds_a_simulation(tmp_path):
    p = _system(tmp_path, "{M: 1.0, D_l: 0.01, end_stop: {position: 0.0, stiffness: 10000.0}}")
    sim = load_setup(p, "sim_svea_tc_df", "main").simulation()
    assert sim.plant.params.M[0] == 1.0
    assert sim.plant.params.environment.stiffness[0] == 1e4


@pytest.mark.parametrize("plant_line, name", [
    ("{M: -1.0}", "plant.M"),
    ("{M: .nan}", "plant.M"),
    ("{M: 1.0, inertia: 2.0}", "plant.inertia"),
    ("{M: 1.0, end_stop: {position: 0.0, stiffnes: 10.0}}", "plant.end_stop.stiffnes"),
    ("{D_l: 0.01}", "plant.M"),
])
def test_bad_plant_section_through_the_runner(tmp_path, plant_line, name):
    p = _system(tmp_path, plant_line)
    with pytest.raises(ConfigError) as ei:
        load_setup(p, "sim_svea_tc_df", "main").simulation()
    assert name in str(ei.value)


def test_unknown_top_level_system_key(tmp_path):
    p = write(tmp_path, SYSTEM.format(plant="{M: 1.0}") + "extra: 1\n", "sys2.yaml")
    with pytest.raises(ConfigError) as ei:
        load_setup(p, "sim_svea_tc_df", "main")
    assert "extra" in str(ei.value)
