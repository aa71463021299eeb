"""The discrete signal chain of Fig. 11: encoder quantisation, numerical
differentiation, discretised first-order low-pass filters, saturation.

All blocks act element-wise on arrays of shape ``(N,)`` and keep their state
between calls; ``reset`` re-initialises them at a given value (bumpless start).
Built with ``scalar=True`` (one joint) they take and return Python floats: the same
arithmetic in the same order, so the same IEEE results, at a tenth of the cost of
numpy calls on one-element arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import SignalChainParams

ARCSEC = math.pi / (180.0 * 3600.0)
"""One arc second in radians (the 1 arcsec encoder of Sec. V-B)."""


def quantize(x: np.ndarray, resolution: float) -> np.ndarray:
    """Round to the nearest multiple of ``resolution`` (no-op for 0); a float in, a float out."""
    if type(x) is float:
        return quantize_float(x, resolution)
    if resolution <= 0.0:
        return np.asarray(x, dtype=float)
    return np.rint(np.asarray(x) / resolution) * resolution  # rint == round(x, 0), without its wrapper


def quantize_float(x: float, resolution: float) -> float:
    """:func:`quantize` of one float (the same rounding: half to even); non-finite
    values pass through."""
    if resolution <= 0.0:
        return x
    try:
        return round(x / resolution) * resolution
    except (ValueError, OverflowError):   # nan, inf
        return x


def saturate(x: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Symmetric saturation to +-limit (motor torque limit, Table II); floats or arrays."""
    if type(x) is float:
        return min(max(x, -limit), limit)
    return np.minimum(np.maximum(x, -limit), limit)  # == np.clip, at a third of its per-call cost


def _one(value: np.ndarray | float) -> float:
    """The one value of a scalar block's reset argument (a float or a 1-element array)."""
    return float(value) if type(value) is float else float(np.asarray(value, dtype=float).reshape(-1)[0])


class LowPass:
    """First-order low-pass y' = 2*pi*fc*(x - y), discretised exactly for a
    zero-order-held input: y_k = y_{k-1} + a (x_k - y_{k-1}), a = 1 - exp(-2 pi fc T).

    ``fc=None`` makes it a pass-through.  ``scalar``: one joint, in floats.
    """

    def __init__(self, fc: float | None, dt: float, n: int, scalar: bool = False) -> None:
        self.set_cutoff(fc, dt)
        self.scalar = scalar
        self.y = 0.0 if scalar else np.zeros(n)
        self._primed = False

    def set_cutoff(self, fc: float | None, dt: float) -> None:
        """New cut-off; the filter state is kept (no output jump)."""
        self.fc = fc
        self.alpha = 1.0 if fc is None else 1.0 - math.exp(-2.0 * math.pi * fc * dt)

    def reset(self, value: np.ndarray | float = 0.0) -> None:
        self.y = (_one(value) if self.scalar
                  else np.broadcast_to(np.asarray(value, dtype=float), self.y.shape).copy())
        self._primed = True

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The next output.  The returned array is never written to afterwards (the state
        is rebound, not updated in place), so callers may keep it."""
        if not self._primed:
            self.reset(x)
            return self.y
        self.y = self.y + self.alpha * (x - self.y)
        return self.y


class Differentiator:
    """Backward difference (x_k - x_{k-1}) / T, zero on the first sample."""

    def __init__(self, dt: float, n: int, scalar: bool = False) -> None:
        self.dt = dt
        self.scalar = scalar
        self.prev = 0.0 if scalar else np.zeros(n)
        self._primed = False

    def reset(self, value: np.ndarray | float = 0.0) -> None:
        self.prev = (_one(value) if self.scalar
                     else np.broadcast_to(np.asarray(value, dtype=float), self.prev.shape).copy())
        self._primed = True

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self.scalar:
            x = np.array(x, dtype=float)   # a copy: the caller may change its array later
        if not self._primed:
            self.reset(x)
        d = (x - self.prev) / self.dt
        self.prev = x
        return d


class FilteredDerivative:
    """Differentiator followed by a first-order low-pass (the filtered numerical
    derivative of Fig. 11)."""

    def __init__(self, fc: float | None, dt: float, n: int, scalar: bool = False) -> None:
        self.diff = Differentiator(dt, n, scalar)
        self.lpf = LowPass(fc, dt, n, scalar)

    def reset(self, x0: np.ndarray | float = 0.0, xdot0: np.ndarray | float = 0.0) -> None:
        self.diff.reset(x0)
        self.lpf.reset(xdot0)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.lpf(self.diff(x))


@dataclass(slots=True)
class JointEstimate:
    """Signals a controller uses (subscript c in Fig. 11), shape (N,) each (floats for a
    scalar chain)."""

    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    theta: np.ndarray
    thetadot: np.ndarray
    tau_j: np.ndarray
    tau_j_dot: np.ndarray


class SignalChain:
    """Fig. 11: quantised encoders -> numerical derivatives -> low-pass filters.

    qdot_c and thetadot_c are filtered backward differences of the quantised
    positions; qddot_c is the filtered difference of qdot_c (the double derivative
    of q); tau_j_dot_c the filtered difference of the measured joint torque.

    ``optional`` names which of ``thetadot`` and ``tau_j_dot`` are computed (a law
    that reads neither saves their filters each cycle); the others are zero.
    ``scalar`` (``n`` = 1): floats in, a :class:`JointEstimate` of floats out.
    """

    OPTIONAL = ("thetadot", "tau_j_dot")

    def __init__(self, params: SignalChainParams, n: int, optional: tuple[str, ...] | frozenset[str] = OPTIONAL,
                 scalar: bool = False) -> None:
        unknown = set(optional) - set(self.OPTIONAL)
        if unknown:
            raise ValueError(f"optional signals: unknown {sorted(unknown)}; expected a subset of {self.OPTIONAL}")
        self.params = params
        dt = params.dt
        if scalar and n != 1:
            raise ValueError(f"a scalar signal chain is for one joint, got n = {n}")
        self.n = n
        self.scalar = scalar
        self._want_thetadot = "thetadot" in optional
        self._want_tau_j_dot = "tau_j_dot" in optional
        if scalar:
            self._zero = 0.0
        else:
            self._zero = np.zeros(n)
            self._zero.flags.writeable = False
        self._qdot = FilteredDerivative(params.fc_qdot, dt, n, scalar)
        self._qddot = FilteredDerivative(params.fc_qddot, dt, n, scalar)
        self._thetadot = FilteredDerivative(params.fc_thetadot, dt, n, scalar)
        self._tau_j_dot = FilteredDerivative(params.fc_tau_j_dot, dt, n, scalar)

    def set_params(self, params: SignalChainParams) -> None:
        """Change the filter cut-offs at a cycle boundary, keeping every filter's
        state (bumpless); the rate and resolutions are fixed by the hardware."""
        old = self.params
        for k in ("rate_hz", "encoder_resolution", "tau_j_resolution"):
            if getattr(params, k) != getattr(old, k):
                raise ValueError(f"signal.{k} cannot change at runtime ({getattr(old, k)} -> {getattr(params, k)})")
        dt = params.dt
        for fd, fc in ((self._qdot, params.fc_qdot), (self._qddot, params.fc_qddot),
                       (self._thetadot, params.fc_thetadot), (self._tau_j_dot, params.fc_tau_j_dot)):
            fd.lpf.set_cutoff(fc, dt)
        self.params = params

    def reset(self, q: np.ndarray, theta: np.ndarray, tau_j: np.ndarray) -> None:
        """Start at rest at the given measured values (no derivative kick)."""
        z = 0.0 if self.scalar else np.zeros(self.n)
        self._qdot.reset(quantize(q, self.params.encoder_resolution), z)
        self._qddot.reset(z, z)
        self._thetadot.reset(quantize(theta, self.params.encoder_resolution), z)
        self._tau_j_dot.reset(quantize(tau_j, self.params.tau_j_resolution), z)

    def measure(self, q: np.ndarray, theta: np.ndarray, tau_j: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Quantise raw positions and torque as the encoders/sensor would."""
        p = self.params
        # theta is read only through thetadot: left as it is when that is not computed
        th = quantize(theta, p.encoder_resolution) if self._want_thetadot else theta
        return quantize(q, p.encoder_resolution), th, quantize(tau_j, p.tau_j_resolution)

    def update(self, q_m: np.ndarray, theta_m: np.ndarray, tau_j_m: np.ndarray) -> JointEstimate:
        """One sample of already-measured signals -> controller signals."""
        qdot = self._qdot(q_m)
        qddot = self._qddot(qdot)
        thetadot = self._thetadot(theta_m) if self._want_thetadot else self._zero
        tau_j_dot = self._tau_j_dot(tau_j_m) if self._want_tau_j_dot else self._zero
        return JointEstimate(q_m, qdot, qddot, theta_m, thetadot, tau_j_m, tau_j_dot)
