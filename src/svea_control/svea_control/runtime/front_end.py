"""The controller side of Fig. 11 for one cycle: quantise the measured signals,
prime the filters on the first sample (no derivative kick), run the signal chain."""

from __future__ import annotations

import copy

import numpy as np

from ..core.params import SignalChainParams
from ..core.signals import JointEstimate, SignalChain


class SignalFrontEnd:
    """A :class:`~svea_control.core.signals.SignalChain` that starts itself at rest at
    the first sample it sees, and after :meth:`restart` (``scalar``: one joint, in floats)."""

    def __init__(self, params: SignalChainParams, n: int,
                 optional: tuple[str, ...] | frozenset[str] = SignalChain.OPTIONAL, scalar: bool = False) -> None:
        self.params = params
        self.n = n
        self.chain = SignalChain(params, n, optional, scalar)
        self.primed = False

    def set_params(self, params: SignalChainParams) -> None:
        """New cut-offs from the next sample on, filter states kept (bumpless)."""
        if params != self.params:
            self.chain.set_params(params)
            self.params = params

    def restart(self) -> None:
        """Start over at the next sample (after a plant restart or a reset)."""
        self.primed = False

    def update(self, q: np.ndarray, theta: np.ndarray, tau_j: np.ndarray) -> JointEstimate:
        """Raw link position, motor position and joint torque -> controller signals."""
        ch = self.chain
        q_m, th_m, tj_m = ch.measure(q, theta, tau_j)
        if not self.primed:
            ch.reset(q_m, th_m, tj_m)
            self.primed = True
        return ch.update(q_m, th_m, tj_m)

    def fork(self, params: SignalChainParams) -> "SignalFrontEnd":
        """A copy with its filter states, switched to ``params`` (bumpless split)."""
        other = copy.deepcopy(self)
        other.set_params(params)
        return other
