"""The paper's remaining claims in the offline simulator (the nodes run the same cycle):
Theorem 1 with gravity, Remark 4 (SvEA TC-VS) against its non-passive SEA counterpart
(footnote 5), and the Table III gain sets of the experiments (Sec. V-C)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from scipy import signal

from svea_control.core import make_gravity, torque_loop_tf
from svea_control.core.config import resolve_config
from svea_control.core.observer import ObserverParams
from svea_sim.cli import main as sim_main
from svea_sim.metrics import collision_verdict
from svea_sim.runner import load_setup, with_overrides


def observed(system: str, controller: str, scenario: str = "main", **over):
    st = load_setup(system, controller, scenario)
    if over:
        st = with_overrides(st, **over)
    sim = st.simulation(observer=ObserverParams())
    r = sim.run(st.scenario)
    return st, r, sim.observer


# -- Theorem 1 with gravity: the pendulum joint, tau_g feed-forward, the SvEA gravity filter -----

@pytest.fixture(scope="module")
def frictionless_pendulum(tmp_path_factory):
    """The pendulum joint without motor friction: (19) is derived for the model (3)-(5)."""
    d = yaml.safe_load(resolve_config("pendulum_svea", "systems").read_text())
    d["plant"].update(motor_coulomb=0.0, motor_viscous=0.0)
    p = tmp_path_factory.mktemp("sys") / "pendulum_frictionless.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return str(p)


def _tracking_error(system: str, gravity_ff: bool) -> tuple[float, float]:
    """max |(tau_j - tau_g) - T(s) tau_pd| over the first 5 s of the main scenario, ideal mode
    (exact signals, continuous rate), with T(s) of (19); and max |tau_pd| for scale."""
    st = load_setup(system, "sim_svea_tc_df", "main")
    st = with_overrides(st, duration=3.0)   # the step and the push
    tg = st.controller.torque
    if not gravity_ff:
        import dataclasses
        st = dataclasses.replace(st, controller=dataclasses.replace(st.controller,
                                                                    torque=dataclasses.replace(tg, gravity_ff=False)))
    r = st.simulation().run_ideal(st.scenario, dt=2e-4)
    tau_g = make_gravity(st.system.gravity).tau_g(r.q[:, 0])
    tau_pd = r.tau_d[:, 0] - tau_g                     # (6): tau_d = PD + tau_g
    T = torque_loop_tf(st.system.actuator, tg, 0)
    _, y, _ = signal.lsim((T.num[::-1], T.den[::-1]), tau_pd, r.t)
    return float(np.max(np.abs(r.tau_j[:, 0] - tau_g - y))), float(np.max(np.abs(tau_pd)))


def test_theorem_1_with_gravity_tau_j_minus_tau_g_tracks_as_19_says(frictionless_pendulum):
    err, scale = _tracking_error(frictionless_pendulum, gravity_ff=True)
    assert err < 2e-3 * scale
    # without the feed-forward terms (and the SvEA filter of tau_g'') (19) does not hold
    err_off, _ = _tracking_error(frictionless_pendulum, gravity_ff=False)
    assert err_off > 10 * err


def test_theorem_1_with_gravity_the_port_is_passive_in_the_main_scenario():
    st, r, obs = observed("pendulum_svea", "sim_svea_tc_df")
    assert collision_verdict(r, st.scenario.last_step_time).stable
    # the observer takes tau_g off the port (the gravity potential): nothing created
    assert obs.events == 0 and obs.energy_generated_J < 0.02


# -- Remark 4 and footnote 5 -------------------------------------------------------------------

def test_remark_4_svea_tc_vs_is_stable_and_passive_the_sea_tc_vs_baseline_creates_energy():
    st, r, obs = observed("table2_svea", "svea_tc_vs")
    v = collision_verdict(r, st.scenario.last_step_time)
    assert v.stable and obs.events == 0 and obs.energy_generated_J < 0.02
    st2, r2, obs2 = observed("table2_sea", "sea_tc_vs")
    v2 = collision_verdict(r2, st2.scenario.last_step_time)
    # footnote 5: the SEA velocity-servo loop is not passive; after the impact a bounce
    # rises above the one before, and the observer sees the energy it put in
    assert not v2.stable and v2.bounce_peaks[1] > v2.bounce_peaks[0]
    assert obs2.events >= 1 and obs2.energy_generated_J > 5 * obs.energy_generated_J


# -- Table III (Sec. V-C) ------------------------------------------------------------------------

def test_table3_gain_sets_verdicts_and_plots(tmp_path):
    out = tmp_path / "t3"
    assert sim_main(["table3", "--out", str(out)]) == 0
    res = json.loads((out / "summary.json").read_text())
    assert set(res) == {"sea_high", "sea_low", "svea"}
    for s in res.values():
        assert (out / f"{next(k for k, v in res.items() if v is s)}.png").stat().st_size > 10_000
        assert s["passivity"]["sufficient_condition"] and s["guard_accepts"]
    # Fig. 15: SvEA with the simulation's gains is stable and creates no energy
    assert res["svea"]["stable_after_collision"] and res["svea"]["passivity_events"] == 0
    # Fig. 14b: the SEA low gain set is stable after the collision
    assert res["sea_low"]["stable_after_collision"]
    # the SEA sets create energy at the impact where the SvEA set does not (Sec. V: the
    # acceleration feedback L_d K_d qddot_c on quantised signals); the high set's hardware
    # failure (Fig. 14a) is not reproduced by the simulated plant (docs/theory.md)
    for k in ("sea_high", "sea_low"):
        assert res[k]["energy_generated_J"] > 20 * res["svea"]["energy_generated_J"]
    assert (out / "summary.md").read_text().count("|") > 30
