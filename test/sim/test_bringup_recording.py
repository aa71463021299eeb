"""The bring-up's per-cycle recording as a SimResult: gaps (a state that never reached
the observer) are filled, so that one lost sample cannot turn the verdict."""

from __future__ import annotations

import numpy as np

from svea_sim.bringup import Recording, to_result
from svea_sim.scenario import load_scenario
from svea_control.core.config import resolve_config


def test_gaps_are_filled_forward_and_leading_ones_with_the_first_sample():
    rec = Recording(6, 1)
    for k in (1, 2, 4, 5):  # cycles 0 and 3 lost
        rec.put(k, q=np.array([0.1 * k]), qdot=np.zeros(1), tau_j=np.zeros(1), theta=np.zeros(1),
                thetadot=np.zeros(1), tau_m=np.array([5.0]), tau_d=np.zeros(1), q_d=np.zeros(1))
    scen = load_scenario(resolve_config("main", "scenarios"), 1)
    r = to_result(rec, 250.0, scen, np.array([20.0]))
    np.testing.assert_allclose(r.q[:, 0], [0.1, 0.1, 0.2, 0.2, 0.4, 0.5])
    assert np.isfinite(r.qdot).all() and np.isfinite(r.tau_m).all()
    np.testing.assert_allclose(r.t, np.arange(6) / 250.0)
    assert rec.gaps(6)["q"] == 2


def test_trailing_cycles_never_received_are_cut():
    rec = Recording(10, 1)
    for k in range(4):
        rec.put(k, **{f: np.array([1.0]) for f in Recording.FIELDS})
    r = to_result(rec, 100.0, load_scenario(resolve_config("main", "scenarios"), 1), np.array([20.0]))
    assert r.t.size == 4
