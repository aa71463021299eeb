"""Passivity guard for runtime gain changes: a proposed (K_p, K_d, torque gains)
combination is checked against the sufficient condition of its law ((25)-(27) or
(39)) before it may take effect."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import ActuatorParams, ImpedanceGains, TorqueGains
from .passivity import sufficient_condition


@dataclass(frozen=True)
class GuardVerdict:
    """``accepted``: the change may be applied; ``unsafe``: it violates the
    condition and is applied only because the operator allowed unsafe gains;
    ``reason``: one line naming the condition and its margin."""

    accepted: bool
    unsafe: bool
    margin: float
    reason: str


def _fmt(a: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in np.asarray(a).ravel()) + "]"


def describe(impedance: ImpedanceGains, torque: TorqueGains) -> str:
    """Short text of the gains, e.g. for a rejection reason."""
    parts = [f"K_p={_fmt(impedance.K_p)}", f"K_d={_fmt(impedance.K_d)}"]
    if torque.sigma is not None:
        parts.append(f"sigma={_fmt(torque.sigma)}")
    else:
        for k in ("L_d", "L_p", "L_i", "P_w", "I_w"):
            v = getattr(torque, k)
            if np.any(v != 0.0):
                parts.append(f"{k}={_fmt(v)}")
    return ", ".join(parts)


def check_gains(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
                allow_unsafe: bool = False) -> GuardVerdict:
    """Verdict on running ``torque.law`` with these gains."""
    cond = sufficient_condition(actuator, impedance, torque)
    m = cond.margin
    what = f"{torque.law} with {describe(impedance, torque)}"
    if cond.satisfied:
        return GuardVerdict(True, False, m, f"passivity condition {cond.worst} holds (relative margin {m:+.4f}) "
                                            f"for {what}")
    if not cond.values:
        core = f"{cond.note}: {what}"
    else:
        core = f"passivity condition {cond.worst} violated (relative margin {m:+.4f}) for {what}"
    if allow_unsafe:
        return GuardVerdict(True, True, m, f"applied although {core} (allow_unsafe_gains is set)")
    return GuardVerdict(False, False, m, f"rejected: {core}; set allow_unsafe_gains to apply it anyway")


def margin_or_nan(v: GuardVerdict) -> float:
    return v.margin if math.isfinite(v.margin) else float("nan")
