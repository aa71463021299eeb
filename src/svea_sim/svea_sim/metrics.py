"""Verdicts taken from a simulated response -- never from a gain condition."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .simulator import SimResult


def window_envelope(t: np.ndarray, y: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """max |y| over consecutive windows of ``window`` seconds; y has shape (K,) or (K, N).

    Returns (window centre times (W,), envelope (W,) or (W, N)).
    """
    y = np.abs(np.asarray(y))
    if t.size < 2:
        return t.copy(), y.copy()
    dt = float(t[1] - t[0])
    w = max(1, int(round(window / dt)))
    nwin = t.size // w
    yy = y[: nwin * w].reshape((nwin, w) + y.shape[1:])
    centres = t[: nwin * w].reshape(nwin, w).mean(axis=1)
    return centres, yy.max(axis=1)


GROWTH_WINDOW_S = 0.5   # envelope window of growth_rate [s]


def growth_rate(t: np.ndarray, y: np.ndarray, window: float = GROWTH_WINDOW_S, floor: float = 1e-12) -> np.ndarray:
    """Exponential growth rate [1/s] of the envelope of y (K, N), per column.

    A least-squares line through log(envelope) over the later half of the windows
    that stand above ``floor`` times the largest envelope (so that a response that
    decayed to round-off is fitted where it was still decaying).  Positive means
    growing oscillation (energy generation), negative decaying.
    """
    y = np.asarray(y)
    if y.ndim == 1:
        y = y[:, None]
    tc, env = window_envelope(t, y, window)
    out = np.full(y.shape[1], math.nan)
    if env.shape[0] == 0:
        return out  # shorter than one window: no verdict
    for j in range(y.shape[1]):
        e = env[:, j]
        if not np.all(np.isfinite(e)):
            out[j] = math.inf
            continue
        valid = np.flatnonzero(e > floor * max(float(e.max()), 1e-300))
        if valid.size < 4:
            out[j] = -math.inf  # decayed to round-off almost at once
            continue
        last = valid[-1]
        first = valid[0] + (last - valid[0]) // 2
        sel = np.arange(first, last + 1)
        if sel.size < 3:
            sel = valid[-3:]
        out[j] = float(np.polyfit(tc[sel], np.log(e[sel]), 1)[0])
    return out


@dataclass(frozen=True)
class CollisionVerdict:
    """Behaviour after the step into the end stop (Sec. V-B, Fig. 5).

    ``bounce_peaks``: successive maxima of q - q_final after the collision.  The
    interaction is judged stable when, as passivity demands, every bounce is no
    higher than the one before, the motion has died down to a fraction of the
    first bounce by the end, and the motor is not left chattering in saturation.
    """

    stable: bool
    saturation_fraction: float
    final_saturation_fraction: float
    final_peak_to_peak: float
    growth_rate: float
    bounce_peaks: list[float]
    bounces_decreasing: bool


def bounce_peaks(dev: np.ndarray, threshold: float) -> list[float]:
    """Local maxima of ``dev`` above ``threshold``.

    Runs of equal samples count as one: a flat top is one peak, and a repeated sample on a
    rising flank (a lost state filled with the one before) is none.
    """
    keep = np.ones(dev.size, dtype=bool)
    keep[1:] = dev[1:] != dev[:-1]
    d = dev[keep]
    inner = d[1:-1]
    idx = np.flatnonzero((inner > d[:-2]) & (inner > d[2:]) & (inner > threshold)) + 1
    return [float(d[i]) for i in idx]


#: Verdict tolerances for runs against the wall clock (:func:`collision_verdict` keywords).
#: There a command that comes a cycle late is a delay in the loop, and delays inject a little
#: energy at random times.  In a 250 Hz hardware-graph run with one
#: core kept busy by another process:
#:
#: * bounces that had decayed from 10 mrad to 0.2 mrad were re-excited to 0.3-0.4 mrad, so
#:   bounces below 5 % of the first are timing noise (``floor_rel``);
#: * a command held for three cycles kicked the motor into its limit for one or two cycles,
#:   4.6 % of the final window, so up to 10 % is allowed (``tol_sat``).  An unstable contact
#:   chatters between the limits far more: SEA TC-DF with K_d = 20 is saturated 39 % of the
#:   time after the collision, and its second bounce is higher than the first.
REALTIME_VERDICT: dict[str, float] = {"floor_rel": 0.05, "tol_sat": 0.10}


def collision_verdict(r: SimResult, t_collision: float, joint: int = 0, *, tol_sat: float = 0.01,
                      settle: float = 2.0, peak_threshold: float = 2e-4, peak_tol: float = 1e-5,
                      decay: float = 0.5, floor_rel: float = 0.0) -> CollisionVerdict:
    """Judge the post-collision response of one joint of ``r``.

    :param tol_sat: largest saturation fraction allowed over the final ``settle`` seconds
        (at most half of the time after the collision).
    :param peak_tol: absolute slack [rad] when comparing successive bounce heights.
    :param decay: the final peak-to-peak must be below ``decay`` times the first bounce.
    :param floor_rel: bounces lower than ``floor_rel`` times the first one are left out of
        the "every bounce no higher than the one before" test (0 for deterministic runs;
        see :data:`REALTIME_VERDICT` for runs against the wall clock).  A limit cycle or
        growth is still caught: it keeps the bounces above the floor, and ``decay`` bounds
        what is left at the end.
    """
    post = r.t >= t_collision
    # the final window never reaches back into the first half of the post-collision time
    settle = min(settle, 0.5 * (float(r.t[-1]) - t_collision))
    final = r.t >= max(t_collision, float(r.t[-1]) - settle)
    q = r.q[:, joint]
    finite = bool(np.all(np.isfinite(q[post])))  # what happened before the collision is not judged
    sat_post = float(r.saturated[post, joint].mean()) if post.any() else 0.0
    sat_final = float(r.saturated[final, joint].mean()) if final.any() else 0.0
    ptp = float(np.ptp(q[final])) if final.any() and finite else math.inf
    g = float(growth_rate(r.t[post], r.qdot[post, joint:joint + 1], window=0.25)[0]) if post.sum() > 8 else math.nan
    qf = float(np.median(q[final])) if final.any() else math.nan
    peaks = bounce_peaks(q[post] - qf, peak_threshold) if finite else []
    judged = [p for p in peaks if p >= floor_rel * peaks[0]] if peaks else []
    decreasing = all(b <= a + peak_tol for a, b in zip(judged, judged[1:]))
    died_down = ptp < decay * peaks[0] if peaks else ptp < peak_threshold
    stable = finite and sat_final < tol_sat and decreasing and died_down
    return CollisionVerdict(stable, sat_post, sat_final, ptp, g, peaks[:50], decreasing)
