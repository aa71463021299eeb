"""The controller chain of one cycle: signal chain -> impedance law (6) -> torque law.

One :class:`SignalFrontEnd` serves both controllers while their signal-chain
parameters agree on what the impedance law uses (rate, encoder resolution and
the q' and q'' cut-offs): the signals are then computed once per cycle.  When a
change makes them differ, the impedance law gets its own copy of the chain
(with the filter states at the moment of the split, so no signal jumps) and
keeps it.

For one joint the chain runs in floats (``scalar``): the reading is taken out of its
arrays once, the signal chain, both laws and the observer run on Python floats (the
same code and the same IEEE operations as on arrays, at a fraction of the cost of
numpy calls on one-element arrays), and tau_d, its derivative and tau_m go back into
arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..core.params import SignalChainParams
from ..core.signals import JointEstimate
from .front_end import SignalFrontEnd
from .joint import JointReading
from .stages import ExternalTauD, ImpedanceStage, TorqueStage

IMPEDANCE_SIGNALS = ("rate_hz", "encoder_resolution", "fc_qdot", "fc_qddot")
"""The signal-chain parameters the impedance law's signals depend on."""


def same_impedance_signals(a: SignalChainParams, b: SignalChainParams) -> bool:
    return all(getattr(a, k) == getattr(b, k) for k in IMPEDANCE_SIGNALS)


@dataclass(slots=True)
class ChainOutput:
    """What one cycle of the chain produced (arrays of shape (N,); ``est`` holds floats
    when the chain is scalar)."""

    est: JointEstimate
    q_d: np.ndarray
    tau_d: np.ndarray
    tau_d_dot: np.ndarray
    tau_m: np.ndarray | None    # None: no tau_d young enough (split deployment)


class ControllerChain:
    """Impedance stage then torque stage, evaluated on one reading per cycle.

    :param impedance: the impedance stage, with ``impedance_signal`` its signal chain, or
        the tau_d of another process (:class:`ExternalTauD`: the split deployment, and the
        torque node by topic);
    :param torque: the torque stage, with ``torque_signal``; None: the impedance law alone
        (the impedance node by topic: tau_d, no command);
    :param q_d: the desired position in force at a stamp (e.g. a
        :class:`~svea_control.runtime.stages.SetpointSchedule`'s ``at``);
    :param scalar: run in floats (default: for one joint); False keeps the arrays.
    """

    def __init__(self, impedance: ImpedanceStage | ExternalTauD, impedance_signal: SignalChainParams | None,
                 torque: TorqueStage | None, torque_signal: SignalChainParams | None,
                 q_d: Callable[[int], np.ndarray] | None, n: int, scalar: bool | None = None) -> None:
        self.impedance, self.torque, self.q_d = impedance, torque, q_d
        self.external = isinstance(impedance, ExternalTauD)
        self.n = n
        self.scalar = sc = (n == 1) if scalar is None else bool(scalar)
        if sc and n != 1:
            raise ValueError(f"a scalar chain is for one joint, got n = {n}")
        for stage in (impedance, torque):
            if isinstance(stage, (ImpedanceStage, TorqueStage)):
                stage.scalar = sc
        self._zero = np.zeros(n)
        if torque is None:   # the impedance law alone: (6) reads q, q' and q'' only
            if self.external or impedance_signal is None or q_d is None:
                raise ValueError("an impedance-only chain needs the impedance stage, its signals and q_d")
            self.impedance_signal = impedance_signal
            self.front = SignalFrontEnd(impedance_signal, n, (), sc)
            self.front_imp = None
            return
        if self.external:   # split: tau_d comes from another process; only the torque loop's signals here
            impedance_signal = torque_signal
        # the torque law's optional signals only; the impedance law reads q, q', q''
        self.front = SignalFrontEnd(torque_signal, n, torque.ctrl.signals, sc)
        self.impedance_signal = impedance_signal
        self.front_imp: SignalFrontEnd | None = (None if same_impedance_signals(impedance_signal, torque_signal)
                                                 else SignalFrontEnd(impedance_signal, n, (), sc))

    @property
    def shared(self) -> bool:
        """True while one signal chain serves both controllers."""
        return self.front_imp is None

    def restart(self) -> None:
        """Start the signal chains over at the next reading."""
        self.front.restart()
        if self.front_imp is not None:
            self.front_imp.restart()

    def _retune(self, s_t: SignalChainParams | None, s_i: SignalChainParams | None) -> None:
        if s_i is not None:
            self.impedance_signal = s_i
        if s_t is not None:
            self.front.set_params(s_t)
        if self.front_imp is None:
            if not same_impedance_signals(self.impedance_signal, self.front.params):
                # split before this cycle's update: the impedance chain continues from the shared state
                self.front_imp = self.front.fork(self.impedance_signal)
        elif s_i is not None:
            self.front_imp.set_params(s_i)

    def update(self, r: JointReading) -> ChainOutput:
        """One cycle: tuning handed over, signals, (6), the torque law."""
        if self.external:
            return self._update_split(r)
        if self.torque is None:
            return self._update_impedance(r)
        imp, tq = self.impedance, self.torque
        s_t, s_i = tq.begin(), imp.begin()
        if s_t is not None or s_i is not None:
            self._retune(s_t, s_i)
        if imp.restart_chain:  # the impedance node's reset re-primes its signals only
            if self.front_imp is None:
                self.front_imp = self.front.fork(self.impedance_signal)
            self.front_imp.restart()
        q_d = self.q_d(r.stamp_ns)
        if self.scalar:
            q, tau_j = float(r.q[0]), float(r.tau_j[0])
            est = self.front.update(q, float(r.theta[0]), tau_j)
            est_i = est if self.front_imp is None else self.front_imp.update(q, 0.0, tau_j)
            q_d1 = float(q_d[0])
            tau_d, tau_d_dot = imp.update(est_i, q_d1)
            tau_m = tq.update(est, tau_d, tau_d_dot, q_d1, imp.K_p)   # q_d, K_p: for the observer
            return ChainOutput(est, q_d, np.array((tau_d,)), np.array((tau_d_dot,)), np.array((tau_m,)))
        est = self.front.update(r.q, r.theta, r.tau_j)
        est_i = est if self.front_imp is None else self.front_imp.update(r.q, self._zero, r.tau_j)
        tau_d, tau_d_dot = imp.update(est_i, q_d)
        tau_m = tq.update(est, tau_d, tau_d_dot, q_d, imp.gains.K_p)   # q_d, K_p: for the observer
        return ChainOutput(est, q_d, tau_d, tau_d_dot, tau_m)

    def _update_impedance(self, r: JointReading) -> ChainOutput:
        """(6) alone: tau_d and its derivative for the state ``r`` (no command)."""
        imp = self.impedance
        s_i = imp.begin()
        if s_i is not None:
            self.front.set_params(s_i)
            self.impedance_signal = s_i
        if imp.restart_chain:
            self.front.restart()
        q_d = self.q_d(r.stamp_ns)
        if self.scalar:
            est = self.front.update(float(r.q[0]), 0.0, float(r.tau_j[0]))
            tau_d, tau_d_dot = imp.update(est, float(q_d[0]))
            return ChainOutput(est, q_d, np.array((tau_d,)), np.array((tau_d_dot,)), None)
        est = self.front.update(r.q, self._zero, r.tau_j)
        tau_d, tau_d_dot = imp.update(est, q_d)
        return ChainOutput(est, q_d, tau_d, tau_d_dot, None)

    def _update_split(self, r: JointReading) -> ChainOutput:
        """The torque loop on a tau_d received from the impedance process (None when too old:
        the law then does not run, and the caller applies its command rule)."""
        tq = self.torque
        s_t = tq.begin()
        if s_t is not None:
            self.front.set_params(s_t)
        if self.scalar:
            est = self.front.update(float(r.q[0]), float(r.theta[0]), float(r.tau_j[0]))
        else:
            est = self.front.update(r.q, r.theta, r.tau_j)
        ref = self.impedance.at(r.stamp_ns)
        if ref is None:
            return ChainOutput(est, self._zero, self._zero, self._zero, None)
        tau_d, tau_d_dot, q_d = ref
        if self.scalar:
            tau_m = tq.update(est, float(tau_d[0]), float(tau_d_dot[0]), float(q_d[0]))
            return ChainOutput(est, q_d, tau_d, tau_d_dot, np.array((tau_m,)))
        return ChainOutput(est, q_d, tau_d, tau_d_dot, tq.update(est, tau_d, tau_d_dot, q_d))
