"""The Sec. V-A validation: the Fig. 8 stability grid and the Fig. 9 borderline runs.

Every (K_e, K_j, sigma) cell is an independent single joint, so the whole grid is
simulated at once as one N-joint system (the core is vectorised over joints).
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Mapping, Sequence

import numpy as np

from svea_control.core import ActuatorParams, ConfigError, ImpedanceGains, gains_from_sigma, sufficient_condition
from svea_control.core.params import check_range

from .bench_model import BenchParams
from .example import MIN_WINDOWS, Example
from .metrics import GROWTH_WINDOW_S, growth_rate
from .plant import Environment, PlantParams
from .scenario import Scenario, Step
from .simulator import ProgressFn, SimResult, Simulation
from .stability_map import continuous_responses


def grid_cells(ke: Sequence[float], kj: Sequence[float], sigma: Sequence[float]) -> list[tuple[float, float, float]]:
    """All (K_e, K_j, sigma) combinations, K_e slowest."""
    return [(float(a), float(b), float(c)) for a, b, c in itertools.product(ke, kj, sigma)]


NOISE_KEYS = ("tau_j_noise", "encoder_noise")
"""Bench effects a growth-rate verdict cannot judge: they keep a stable loop moving."""


def build_cells(cells: Sequence[tuple[float, float, float]], ex: Example = Example(),
                bench: Mapping[str, Any] | None = None) -> tuple[Simulation, Scenario]:
    """One N-joint closed loop whose joint i is cell i, touching a linear spring K_e at q = 0;
    ``bench``: a bench section (:mod:`svea_sim.bench_model`) for every cell."""
    n = len(cells)
    K_e = np.array([c[0] for c in cells])
    K_j = np.array([c[1] for c in cells])
    sig = np.array([c[2] for c in cells])
    act = ActuatorParams.create(B=ex.B, K_j=K_j, D_j=ex.D_j, n=n)
    check_range("environment.K_e", K_e, ge=0.0)   # 0: no environment
    env = Environment(np.zeros(n), K_e, np.zeros(n), np.ones(n), bilateral=True)
    plant = PlantParams(np.full(n, ex.M), np.full(n, ex.D_l), np.zeros(n), np.zeros(n), 1e-3, env)
    imp = ImpedanceGains.create(ex.K_p, ex.K_d, n=n)
    tg = gains_from_sigma(ex.law, act, sig)
    sim = Simulation(act, plant, imp, tg, bench=BenchParams.from_dict(bench, n) if bench else None)
    scen = Scenario("fig8", 20.0, np.zeros(n), (Step(0.0, np.full(n, ex.q_d)),))
    return sim, scen


METHODS = ("exact", "rk4")
"""How ideal mode solves the cells: the exact step response of the linear closed loop
(:func:`svea_sim.stability_map.continuous_responses`, as ``svea-sim map`` judges), or RK4
on :meth:`Simulation.ideal_rhs` (the controller evaluated at every stage), which also
gives the trajectories."""


def run_cells(cells: Sequence[tuple[float, float, float]], *, duration: float = 20.0, dt: float = 5e-4,
              ex: Example = Example(), ideal: bool = True, method: str = "exact",
              progress: ProgressFn | None = None,
              bench: Mapping[str, Any] | None = None) -> tuple[list[dict], SimResult | None]:
    """Simulate the cells (ideal mode, or the discrete 3 kHz controller on exact
    encoders); the verdict is the sign of the measured growth rate of |qdot|, fitted
    over envelope windows, so ``duration`` must hold at least MIN_WINDOWS of them.

    Ideal mode by ``method`` (:data:`METHODS`): ``exact`` returns no trajectories (None),
    ``rk4`` integrates with step ``dt``.  The cells are linear (a linear spring, no
    friction, no saturation), so the exact response is the ideal loop's true one.

    ``bench`` (discrete mode only): the bench model's delays, sensor dynamics, current-loop
    lag, offset or friction in every cell; its noise is refused, since a growth rate cannot
    judge a loop that noise keeps moving."""
    if bench:
        if ideal:
            raise ConfigError("--bench", "the bench model acts on the discrete loop: drop --ideal")
        noisy = [k for k in NOISE_KEYS if bench.get(k)]
        if noisy:
            raise ConfigError("--bench", f"{', '.join(noisy)}: the growth-rate verdict needs a response that noise "
                                         f"does not keep moving (svea-sim bench-study judges noisy runs)")
    if not duration >= MIN_WINDOWS * GROWTH_WINDOW_S:
        raise ConfigError("duration", f"{duration:g} s is too short for a growth rate: it is fitted over "
                                      f"{GROWTH_WINDOW_S:g} s windows, give at least {MIN_WINDOWS * GROWTH_WINDOW_S:g} s")
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ConfigError("dt", f"must be a finite step > 0 [s], got {dt!r}")
    if method not in METHODS:
        raise ConfigError("method", f"expected one of {', '.join(METHODS)}, got {method!r}")
    sim, scen = build_cells(cells, ex, bench)
    scen = scen.with_duration(duration)
    res: SimResult | None = None
    if ideal and method == "exact":
        t, qdot = continuous_responses(cells, duration, ex, progress=progress)
    else:
        if ideal:
            res = sim.run_ideal(scen, dt=dt, log_every=max(1, int(round(1e-3 / dt))), progress=progress)
        else:
            res = sim.run(scen, progress=progress)
        t, qdot = res.t, res.qdot
    g = growth_rate(t, qdot)
    cond = sufficient_condition(sim.actuator, sim.impedance.gains, sim.torque.gains)
    rows = []
    for i, (ke, kj, s) in enumerate(cells):
        rows.append({"K_e": ke, "K_j": kj, "sigma": s, "stable": bool(g[i] < 0.0),
                     "condition": bool(cond.margins["(39)"][i] > 0.0), "growth_rate": float(g[i])})
    return rows, res
