"""A dense Fig. 8 stability map: the (sigma, K_j) plane for each K_e, judged two ways.

* **ideal continuous loop, time domain, as the sweep judges it**: each cell's step
  response (q_d = 0.1 from rest, the setup of Sec. V-A) is the exact solution of the
  linear closed loop z' = A z + b q_d (:func:`svea_control.core.sampled.continuous_closed_loop`,
  read off the law's own code), sampled every 1 ms by its matrix exponential, all cells
  at once; the verdict is :func:`~svea_sim.metrics.growth_rate` of |qdot| < 0, exactly as
  :func:`svea_sim.sweep.run_cells` judges its RK4 runs.
* **sampled loop** at ``rate_hz`` with ``delay`` cycles (core/sampled.py): spectral
  radius of the one-period map < 1.

Both are drawn against the curve of (48) (sigma^2 - sigma > 5 + 0.1 K_j for the example).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.linalg

from svea_control.core import ActuatorParams, ConfigError, ImpedanceGains, gains_from_sigma, sufficient_condition
from svea_control.core.sampled import Link, closed_loop, continuous_closed_loop

from .metrics import GROWTH_WINDOW_S, growth_rate
from .simulator import ProgressFn
from .example import MIN_WINDOWS, Example

LOG_DT = 1e-3       # [s] the sweep's log step, on which growth_rate fits

#: shares of a map's wall time, for its progress (measured on the default grid, 53 s here): the
#: matrix exponentials and the stepping of :func:`continuous_responses`, the growth rates,
#: the sampled loops
SHARE_EXPM, SHARE_STEPS, SHARE_GROWTH = 0.55, 0.27, 0.06    # the sampled loops: the rest (0.12)


@dataclass(frozen=True)
class MapSpec:
    K_e: tuple[float, ...] = (100.0, 10000.0)
    sigma: tuple[float, ...] = tuple(np.linspace(2.0, 10.0, 80))
    K_j: tuple[float, ...] = tuple(np.linspace(50.0, 600.0, 50))
    rate_hz: float = 3000.0
    delay: int = 0
    duration: float = 20.0

    def __post_init__(self) -> None:
        if not self.duration >= MIN_WINDOWS * GROWTH_WINDOW_S:
            raise ConfigError("duration", f"{self.duration:g} s is too short for a growth rate: give at least "
                                          f"{MIN_WINDOWS * GROWTH_WINDOW_S:g} s")
        for name in ("K_e", "sigma", "K_j"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.size == 0 or not np.all(np.isfinite(v)):
                raise ConfigError(name, f"expected finite values, got {list(v)}")
        if np.any(np.asarray(self.K_e) < 0) or np.any(np.asarray(self.sigma) <= 0) or np.any(np.asarray(self.K_j) <= 0):
            raise ConfigError("grid", "K_e must be >= 0, sigma and K_j > 0")


def _cell_loop(ex: Example, K_e: float, K_j: float, sigma: float):
    act = ActuatorParams.create(B=ex.B, K_j=K_j, D_j=ex.D_j)
    imp = ImpedanceGains.create(ex.K_p, ex.K_d)
    tg = gains_from_sigma(ex.law, act, sigma)
    return act, imp, tg


def _reporting(progress: ProgressFn | None, start: float, share: float, total: int):
    """A reporter for the items 0..total-1 of one phase: ``progress`` over [start, start +
    share] of the whole, at most about 200 times."""
    every = max(1, total // 200)

    def report(i: int) -> None:
        if progress is not None and i % every == 0:
            progress(start + share * i / total)
    return report


def continuous_responses(cells: Sequence[tuple[float, float, float]], duration: float,
                         ex: Example = Example(), *, progress: ProgressFn | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """|qdot| of every cell's step response on the 1 ms grid: (t (T,), qdot (T, N)).
    ``progress`` is called with the completed fraction, from 0 to 1."""
    expm_share = SHARE_EXPM / (SHARE_EXPM + SHARE_STEPS)
    report = _reporting(progress, 0.0, expm_share, len(cells))
    mats = []
    for i, (K_e, K_j, sigma) in enumerate(cells):
        report(i)
        act, imp, tg = _cell_loop(ex, K_e, K_j, sigma)
        A, b = continuous_closed_loop(act, imp, tg, Link(M=ex.M, D_l=ex.D_l, K_e=K_e))
        n = A.shape[0]
        Aa = np.zeros((n + 1, n + 1))        # the constant q_d as a state
        Aa[:n, :n], Aa[:n, n] = A, b * ex.q_d
        mats.append(scipy.linalg.expm(Aa * LOG_DT))
    Phi = np.stack(mats)                      # (N, n+1, n+1)
    steps = int(round(duration / LOG_DT))
    z = np.zeros((len(cells), Phi.shape[1]))
    z[:, -1] = 1.0
    qdot = np.empty((steps, len(cells)))
    PhiT = np.ascontiguousarray(np.transpose(Phi, (0, 2, 1)))
    report = _reporting(progress, expm_share, 1.0 - expm_share, steps)
    for k in range(steps):
        report(k)
        qdot[k] = z[:, 1]
        z = np.einsum("ni,nij->nj", z, PhiT)
    if progress is not None:
        progress(1.0)
    return np.arange(steps) * LOG_DT, qdot


def stability_map(spec: MapSpec, ex: Example = Example(), *, progress: ProgressFn | None = None) -> list[dict]:
    """One entry per (K_e, K_j, sigma) cell: (48), the continuous and the sampled verdicts.
    ``progress`` is called with the completed fraction, from 0 to 1 (as ``svea-sim run``'s
    simulations do)."""
    cells = [(float(ke), float(kj), float(s)) for ke in spec.K_e for kj in spec.K_j for s in spec.sigma]
    cont = SHARE_EXPM + SHARE_STEPS
    t, qdot = continuous_responses(cells, spec.duration, ex,
                                   progress=None if progress is None else lambda f: progress(cont * f))
    g = growth_rate(t, qdot)
    report = _reporting(progress, cont + SHARE_GROWTH, 1.0 - cont - SHARE_GROWTH, len(cells))
    rows = []
    for i, (K_e, K_j, sigma) in enumerate(cells):
        report(i)
        act, imp, tg = _cell_loop(ex, K_e, K_j, sigma)
        cond = sufficient_condition(act, imp, tg)
        cl = closed_loop(act, imp, tg, spec.rate_hz, spec.delay, Link(M=ex.M, D_l=ex.D_l, K_e=K_e))
        rho = cl.spectral_radius[0]
        rows.append({"K_e": K_e, "K_j": K_j, "sigma": sigma, "condition_48": bool(cond.satisfied),
                     "stable_continuous": bool(g[i] < 0.0), "growth_rate": float(g[i]),
                     "stable_sampled": bool(rho < 1.0), "spectral_radius": float(rho),
                     "sampled_growth_rate": float(spec.rate_hz * math.log(rho)) if rho > 0 else -math.inf})
    if progress is not None:
        progress(1.0)
    return rows


def sigma_48(K_j: np.ndarray, ex: Example = Example()) -> np.ndarray:
    """The (48) boundary: the smallest sigma meeting (39) under (47), per K_j (closed form
    of sigma^2 - sigma = (D_j K_p + K_j K_d) / (D_j K_d) ... for the example's numbers)."""
    c = (ex.D_j * ex.K_p + np.asarray(K_j) * ex.K_d) / (ex.D_j * ex.K_d)   # 5 + 0.1 K_j for Sec. V-A
    return 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * c))


def summary(rows: Sequence[dict]) -> dict:
    """Counts per K_e: cells, meeting (48), unstable continuous / sampled among those."""
    out: dict[str, dict] = {}
    for ke in sorted({r["K_e"] for r in rows}):
        rs = [r for r in rows if r["K_e"] == ke]
        met = [r for r in rs if r["condition_48"]]
        out[f"{ke:g}"] = {"cells": len(rs), "meet_48": len(met),
                          "meet_48_unstable_continuous": sum(not r["stable_continuous"] for r in met),
                          "meet_48_unstable_sampled": sum(not r["stable_sampled"] for r in met),
                          "stable_continuous": sum(r["stable_continuous"] for r in rs),
                          "stable_sampled": sum(r["stable_sampled"] for r in rs)}
    return out
