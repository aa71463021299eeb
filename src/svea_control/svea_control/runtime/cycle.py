"""The control cycle: ``read -> update -> write`` once per period, ROS-free.

This is the only place a closed-loop cycle is written.  The offline simulator's
discrete mode runs it against the simulated plant in a plain loop; the joint host
node (plant or CAN hardware, composed with the controllers) runs it in its paced
cycle thread and publishes what it returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import time

import numpy as np

from .chain import ChainOutput, ControllerChain
from .joint import JointInterface, JointReading


@dataclass(slots=True)
class CycleResult:
    """One cycle: the reading, what the chain computed, and the motor torque written
    (zero under safe torque off; the previous command with a one-sample delay)."""

    reading: JointReading
    out: ChainOutput
    tau_m: np.ndarray
    read_ns: int = 0       # perf_counter_ns when the reading was in
    command_ns: int = 0    # ... when the command was ready, before it was written


class ControlCycle:
    """Closes the loop of ``joint`` through ``chain``.

    :param delay_samples: 0 applies the command over the period that follows its
        sample; 1 one period later (the computation delay of Fig. 11).

    Safe torque off (:attr:`sto`) writes zero while the chain keeps running, so the
    filters stay warm and the loop resumes without a kick.
    """

    def __init__(self, joint: JointInterface, chain: ControllerChain, delay_samples: int = 0) -> None:
        if delay_samples not in (0, 1):
            raise ValueError(f"delay_samples must be 0 or 1, got {delay_samples!r}")
        self.joint, self.chain, self.delay = joint, chain, delay_samples
        self.sto = False
        self.counts = {"cycles": 0, "no_state": 0}
        self._zero = np.zeros(joint.n)
        self._held = self._zero

    def step(self) -> CycleResult | None:
        """One period; None when the joint sent no state (nothing is written)."""
        r = self.joint.read()
        t_read = time.perf_counter_ns()
        self.counts["cycles"] += 1
        if r is None:
            self.counts["no_state"] += 1
            return None
        out = self.chain.update(r)
        cmd = self._zero if self.sto else out.tau_m
        if self.delay:
            tau, self._held = self._held, cmd
        else:
            tau = cmd
        t_cmd = time.perf_counter_ns()
        self.joint.write(tau)
        return CycleResult(r, out, tau, t_read, t_cmd)
