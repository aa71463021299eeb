"""Fuzzing the shipped configs with hypothesis (derandomized): one random mutation of a
shipped system, controller or scenario file (a key removed; a value replaced by a string,
NaN, inf, a bool, None, a list, a mapping or a negative number).  Loading it either
succeeds with finite values, or raises ConfigError naming the mutated key; never anything
else.  The plant section is checked where it is read (svea_sim's PlantParams)."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from svea_control.core import ConfigError
from svea_control.core.config import config_dir, controller_from_dict, system_from_dict
from svea_control.core.scenario import scenario_from_dict

FUZZ = settings(derandomize=True, deadline=None, max_examples=300, suppress_health_check=[HealthCheck.too_slow])
ROOT = config_dir()
SYSTEMS = {p.stem: yaml.safe_load(p.read_text()) for p in sorted((ROOT / "systems").glob("*.yaml"))}
CONTROLLERS = {p.stem: yaml.safe_load(p.read_text()) for p in sorted((ROOT / "controllers").glob("*.yaml"))}
SCENARIOS = {p.stem: yaml.safe_load(p.read_text()) for p in sorted((ROOT / "scenarios").glob("*.yaml"))}
PAIRS = {"table3_sea_high": "table2_sea", "table3_sea_low": "table2_sea", "sim_sea_tc_df_kd20": "table2_sea",
         "sim_sea_tc_df_kd5": "table2_sea", "sea_tc_vs": "table2_sea"}
REPLACEMENTS = ["400", "x", math.nan, math.inf, -math.inf, True, None, [1.0, 2.0, 3.0], [], {"a": 1}, -1.0, 0]
SKIP_SECTIONS = {"plant", "description"}


def leaves(d: Any, path: tuple = ()) -> list[tuple]:
    """Every key path of the mapping (mappings and their leaves), outside SKIP_SECTIONS."""
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            if not path and k in SKIP_SECTIONS:
                continue
            out.append(path + (k,))
            out += leaves(v, path + (k,))
    return out


def mutate(d: dict, path: tuple, how: Any) -> dict:
    d = copy.deepcopy(d)
    parent = d
    for k in path[:-1]:
        parent = parent[k]
    if how == "delete":
        del parent[path[-1]]
    else:
        parent[path[-1]] = how
    return d


def finite(obj: Any) -> bool:
    """Every float of ``obj`` is finite (tau_m_max may be +inf: no limit, given explicitly)."""
    for k, v in (vars(obj).items() if hasattr(obj, "__dict__") else ()):
        if k == "tau_m_max":
            v = np.where(np.isposinf(v), 0.0, v)
        if isinstance(v, np.ndarray) and v.dtype.kind == "f" and not np.all(np.isfinite(v)):
            return False
        if isinstance(v, float) and not math.isfinite(v):
            return False
    return True


def check(load, d: dict, path: tuple, how: Any) -> None:
    bad = mutate(d, path, how)
    try:
        out = load(bad)
    except ConfigError as exc:
        text = f"{exc.name}: {exc.message}"
        assert any(str(k) in text for k in path), (path, how, text)
        return
    for part in (out if isinstance(out, tuple) else (out,)):
        for sub in vars(part).values() if hasattr(part, "__dict__") else ():
            assert finite(sub), (path, how, sub)


mutation = st.one_of(st.just("delete"), st.sampled_from(REPLACEMENTS))


@FUZZ
@given(name=st.sampled_from(sorted(SYSTEMS)), data=st.data(), how=mutation)
def test_system_mutations_load_or_name_the_key(name, data, how) -> None:
    d = SYSTEMS[name]
    path = data.draw(st.sampled_from(leaves(d)))
    check(system_from_dict, d, path, how)


@FUZZ
@given(name=st.sampled_from(sorted(CONTROLLERS)), data=st.data(), how=mutation)
def test_controller_mutations_load_or_name_the_key(name, data, how) -> None:
    d = CONTROLLERS[name]
    actuator = system_from_dict(SYSTEMS[PAIRS.get(name, "table2_svea")]).actuator
    path = data.draw(st.sampled_from(leaves(d)))
    check(lambda x: controller_from_dict(x, actuator), d, path, how)


def _joints(scenario: dict) -> int:
    """The joint count a shipped scenario is written for: its q0's length."""
    q0 = scenario.get("q0", 0.0)
    return len(q0) if isinstance(q0, list) else 1


@FUZZ
@given(name=st.sampled_from(sorted(SCENARIOS)), data=st.data(), how=mutation)
def test_scenario_mutations_load_or_name_the_key(name, data, how) -> None:
    d = SCENARIOS[name]
    path = data.draw(st.sampled_from(leaves(d)))
    check(lambda x: scenario_from_dict(x, _joints(d)), d, path, how)


def test_the_shipped_files_load_unmutated() -> None:
    for name, d in SYSTEMS.items():
        system_from_dict(d)
    for name, d in CONTROLLERS.items():
        controller_from_dict(d, system_from_dict(SYSTEMS[PAIRS.get(name, "table2_svea")]).actuator)
    for d in SCENARIOS.values():
        scenario_from_dict(d, _joints(d))


@pytest.mark.parametrize("text", ["K_j: [", "\tx: 1", "a: *b"])
def test_broken_yaml_is_a_config_error(tmp_path, text) -> None:
    from svea_control.core.config import load_yaml
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_yaml(p)
