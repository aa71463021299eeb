"""The replay scenario rebuilt from recorded q_d / tau_ext samples applies the same
values at every recorded cycle as the scenario that produced them."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from svea_control.core.config import resolve_config
from svea_control.core.scenario import load_scenario
from svea_sim.analysis.replay import recorded_scenario


def test_main_scenario_round_trip() -> None:
    scen = load_scenario(resolve_config("main", "scenarios"), 1)
    rate = 3000.0
    k = np.arange(int(scen.duration * rate))
    stamps = np.rint(k * 1e9 / rate).astype(np.int64)
    q_d = np.array([scen.q_d_ns(int(s)) for s in stamps])
    tau_ext = np.array([scen.tau_ext_ns(int(s)) for s in stamps])
    run = SimpleNamespace(t=stamps * 1e-9, q_d=q_d, tau_ext=tau_ext, dt=1 / rate, scenario=scen,
                          q=np.zeros_like(q_d), path="x.mcap")
    rebuilt = recorded_scenario(run)
    assert np.array_equal(np.array([rebuilt.q_d_ns(int(s)) for s in stamps]), q_d)
    assert np.array_equal(np.array([rebuilt.tau_ext_ns(int(s)) for s in stamps]), tau_ext)
    assert [s.t for s in rebuilt.q_d_steps] == [0.0, 6.0]
    assert rebuilt.last_step_time == scen.last_step_time
