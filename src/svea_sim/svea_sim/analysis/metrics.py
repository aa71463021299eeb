"""Metrics of a recorded run (see :func:`analyze` in :mod:`.report` for the whole set)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from svea_control.core.gravity import make_gravity
from svea_control.core.observer import ObserverParams, PassivityObserver

from ..simulator import SimResult
from .run import RunData


def _finite_rows(*arrays: np.ndarray) -> np.ndarray:
    ok = np.ones(arrays[0].shape[0], dtype=bool)
    for a in arrays:
        ok &= np.all(np.isfinite(a), axis=1)
    return ok


def tracking(run: RunData, mask: np.ndarray | None = None) -> dict[str, float]:
    """Torque tracking error e = tau_d - tau_j (the inner loop's job): RMS and max |e| [Nm]."""
    e = run.tau_d - run.tau_j
    ok = _finite_rows(e) & (mask if mask is not None else True)
    if not ok.any():
        return {"rms_Nm": math.nan, "max_Nm": math.nan, "samples": 0}
    e = e[ok]
    return {"rms_Nm": float(np.sqrt(np.mean(e ** 2))), "max_Nm": float(np.max(np.abs(e))), "samples": int(ok.sum())}


def saturation_fraction(run: RunData, mask: np.ndarray | None = None) -> float:
    """Fraction of cycles with the applied motor torque at its limit."""
    lim = run.system.actuator.tau_m_max
    ok = _finite_rows(run.tau_m) & (mask if mask is not None else True)
    if not ok.any():
        return math.nan
    return float(np.mean(np.any(np.abs(run.tau_m[ok]) >= lim * (1 - 1e-9), axis=1)))


def q_d_steps(run: RunData, joint: int = 0) -> list[int]:
    """Row indices where the q_d in force changes (the first row with a q_d counts)."""
    qd = run.q_d[:, joint]
    rows = np.flatnonzero(np.isfinite(qd))
    if rows.size == 0:
        return []
    vals = qd[rows]
    return [int(rows[0])] + [int(r) for r in rows[1:][vals[1:] != vals[:-1]]]


@dataclass
class StepResponse:
    t_step: float
    q_from: float
    q_to: float
    overshoot_percent: float
    settling_time_s: float      # into +-2 % of the step size and staying there (nan: never)
    final_error: float


def step_response(t: np.ndarray, q: np.ndarray, t0: float, t1: float, q_from: float, q_to: float,
                  band: float = 0.02) -> StepResponse:
    """Overshoot and 2 % settling time of q over [t0, t1) after a set-point step."""
    m = (t >= t0) & (t < t1) & np.isfinite(q)
    size = q_to - q_from
    if not m.any() or size == 0:
        return StepResponse(t0, q_from, q_to, math.nan, math.nan, math.nan)
    y = (q[m] - q_from) / size          # 0 -> 1
    tt = t[m]
    overshoot = max(0.0, float(np.max(y)) - 1.0) * 100.0
    outside = np.flatnonzero(np.abs(y - 1.0) > band)
    if outside.size == 0:
        ts = 0.0
    elif outside[-1] + 1 < y.size:
        ts = float(tt[outside[-1] + 1] - t0)
    else:
        ts = math.nan
    return StepResponse(t0, q_from, q_to, overshoot, ts, float(q[m][-1] - q_to))


@dataclass
class EnergyCheck:
    """Energy balance of the torque-controlled actuator at the link, over each
    stretch of constant q_d: the torque node's online passivity observer
    (:class:`svea_control.core.observer.PassivityObserver`) run over the recorded rows.

    The actuator drives the link with tau_j; the desired impedance (6) stores
    S_vs = 1/2 K_p (q - q_d)^2 and dissipates through K_d.  With
    G(t) = int (tau_j - tau_g) dq + S_vs(t) (tau_g of the system's gravity model: the work
    against gravity is stored in the links, not created), the work the actuator did on the link beyond what
    its virtual spring released, ``generated`` is the largest rise G(t2) - G(t1),
    t1 <= t2, within a stretch (summed over joints): energy the actuator created over
    some interval.  The ideal impedance has dG/dt = -K_d qdot^2 <= 0; a passive inner
    loop can release at most its small internal storage (motor, controller states); an
    energy-generating loop keeps adding.  ``passive`` = generated <= ``tolerance``.
    (Main scenario, offline: SvEA TC-DF 0.004 J; SvEA with sigma = 3, below (39):
    0.95 J; the SEA TC-DF law is never passive, Sec. IV.)
    """

    generated_J: float
    tolerance_J: float
    passive: bool
    port_energy_J: float               # int tau_ext qdot dt over the run (what the environment/operator put in)
    segments: list[dict] = field(default_factory=list)
    curve_t: np.ndarray | None = None
    curve_J: np.ndarray | None = None


def virtual_spring_energy(run: RunData, K_p: np.ndarray) -> np.ndarray:
    """S_vs = 1/2 K_p (q - q_d)^2 per row, summed over joints [J]."""
    return np.sum(0.5 * K_p * (run.q - run.q_d) ** 2, axis=1)


def _cumtrapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])


def largest_rise(y: np.ndarray) -> tuple[float, int]:
    """max over i <= j of y[j] - y[i], and the j where it is reached."""
    if y.size == 0:
        return math.nan, 0
    r = y - np.minimum.accumulate(y)
    j = int(np.argmax(r))
    return float(r[j]), j


def energy_check(run: RunData, K_p: np.ndarray, tol_abs: float = 0.02, tol_rel: float = 0.005) -> EnergyCheck:
    """The balance above; tolerance = tol_abs + tol_rel * (largest S_vs at a stretch start)."""
    K_p = np.broadcast_to(np.asarray(K_p, dtype=float), (run.q.shape[1],)).copy()
    S = virtual_spring_energy(run, K_p)
    ok = np.isfinite(S) & np.all(np.isfinite(run.tau_j), axis=1) & np.all(np.isfinite(run.qdot), axis=1)
    starts = q_d_steps(run) + [run.t.size]
    # the port is (-qdot, tau_j - tau_g): the work against gravity is stored, not created
    system = getattr(run, "system", None)   # a SimResult has none: its tau_j is the port torque
    gravity = make_gravity(system.gravity) if system is not None else None
    curve = np.full(run.t.size, np.nan)
    segs, s_ref = [], 0.0
    dt = float(np.median(np.diff(run.t))) if run.t.size > 1 else 1.0
    for a, b in zip(starts[:-1], starts[1:]):
        idx = np.arange(a, b)
        idx = idx[ok[idx]]
        if idx.size < 2:
            continue
        obs = PassivityObserver(run.q.shape[1], dt, ObserverParams(tol_abs=tol_abs, tol_rel=tol_rel), gravity)
        best, at = 0.0, int(idx[0])
        for i in idx:
            obs.observe(run.q[i], run.qdot[i], run.tau_j[i], run.q_d[i], K_p)
            curve[i] = float(obs.G.sum() - S[idx[0]])
            ex = float(obs.excess.sum())
            if ex > best:
                best, at = ex, int(i)
        s_ref = max(s_ref, float(S[idx[0]]))
        segs.append({"t_start": float(run.t[idx[0]]), "t_end": float(run.t[idx[-1]]), "S_vs_start_J": float(S[idx[0]]),
                     "generated_J": best, "at_t": float(run.t[at]), "final_J": float(curve[idx[-1]])})
    generated = max((s["generated_J"] for s in segs), default=math.nan)
    tol = tol_abs + tol_rel * s_ref
    Pe = np.sum(run.tau_ext * run.qdot, axis=1)
    Pe = np.where(np.isfinite(Pe), Pe, 0.0)
    port_total = float(_cumtrapz(Pe, run.t)[-1]) if run.t.size > 1 else 0.0
    return EnergyCheck(generated, tol, bool(generated <= tol), port_total, segs, run.t, curve)


def ffill(a: np.ndarray) -> np.ndarray:
    """Copy of ``a`` (K, N) with non-finite rows filled by the previous finite sample
    (leading gaps by the first one)."""
    a = a.copy()
    for j in range(a.shape[1]):
        col = a[:, j]
        bad = ~np.isfinite(col)
        if bad.any() and (~bad).any():
            idx = np.where(~bad, np.arange(col.size), 0)
            np.maximum.accumulate(idx, out=idx)
            col[:] = col[idx]
            first = int(np.flatnonzero(~bad)[0])
            col[:first] = col[first]
    return a


def to_sim_result(run: RunData) -> SimResult:
    """The run as a SimResult (gaps filled with the previous sample) for the offline
    simulator's metrics and plots."""
    fill = ffill
    q = fill(run.q)
    qdot = fill(run.qdot)
    qddot = np.gradient(qdot, run.t, axis=0) if run.t.size > 1 else np.zeros_like(qdot)
    tau_m = fill(run.tau_m_cmd if np.isfinite(run.tau_m_cmd).any() else run.tau_m)
    sat = np.abs(tau_m) >= run.system.actuator.tau_m_max * (1 - 1e-9)
    return SimResult(t=run.t.copy(), q=q, qdot=qdot, qddot=qddot, qddot_c=np.full_like(q, np.nan),
                     theta=fill(run.theta), tau_j=fill(run.tau_j), tau_d=fill(run.tau_d), tau_m=tau_m,
                     q_d=fill(run.q_d), tau_ext=run.tau_ext.copy(), saturated=sat,
                     meta={"mode": "recorded", "dt": run.dt, "source": str(run.path),
                           "tau_m_max": run.system.actuator.tau_m_max.tolist()})
