"""``impedance_controller``: the link-side impedance law (6) as a node.

Triggered by each link state: runs the Fig. 11 signal chain for qdot_c, qddot_c
and publishes ``tau_d`` (effort tau_d, velocity d(tau_d)/dt, position q_d) stamped
with the state it answers.  q_d comes from the ``q_d`` parameter (immediate) or
from timed set-points on the ``q_d`` topic (applied from their stamp on).

``stiffness`` (K_p) and ``damping`` (K_d) change at runtime; a change is
validated by the passivity guard together with the torque node's gains and
applies at the next cycle (the law is static, so there is nothing to jump).
"""

from __future__ import annotations

import bisect
import math
import time
from typing import Any, Sequence

import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from svea_msgs_py import qos, topics
from svea_msgs_py.convert import DesiredTorque, JointStateWriter, LinkState, MessageError, TimedSetpoint

from ..core import ConfigError, ImpedanceController, ImpedanceGains, SignalChain, make_gravity
from ..core.config import TORQUE_PARAM_KEYS, resolve_config, torque_from_params, torque_to_params
from ..core.guard import check_gains
from ..core.params import SignalChainParams
from ..core.scenario import load_scenario
from .common import accept, declare, main_for, reject
from .controller_base import ControllerNode
from .gains_sync import PeerGains

FILTER_KEYS = ("fc_qdot", "fc_qddot")
TUNABLE = {"stiffness", "damping", "q_d", "allow_unsafe_gains", *FILTER_KEYS}


class ImpedanceControllerNode(ControllerNode):
    """The outer impedance loop node (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(topics.IMPEDANCE_CONTROLLER, **kwargs)
        n, ctl = self.n, self.ctl
        declare(self, "stiffness", ctl.impedance.K_p.tolist(), "K_p of (6) per joint [Nm/rad]", constraints="each > 0")
        declare(self, "damping", ctl.impedance.K_d.tolist(), "K_d of (6) per joint [Nm s/rad]", constraints="each > 0")
        declare(self, "q_d", [0.0] * n, "desired link position per joint [rad] (applies at once)")
        declare(self, "scenario_file", "", "optional scenario YAML: its q_d schedule is applied by this node",
                read_only=True)
        declare(self, "q_d_limit", math.pi, "refuse q_d set-points beyond this magnitude [rad]", lo=0.0,
                read_only=True)
        sp = ctl.signal
        declare(self, "rate_hz", sp.rate_hz, "control rate [Hz]", lo=1.0, hi=20000.0, read_only=True)
        declare(self, "encoder_resolution", sp.encoder_resolution, "encoder quantisation [rad]", lo=0.0,
                read_only=True)
        for k in FILTER_KEYS:
            v = getattr(sp, k)
            declare(self, k, 0.0 if v is None else float(v), f"low-pass cut-off [Hz] of {k[3:]} (0: none)",
                    lo=0.0, hi=0.5 * sp.rate_hz)
        self.declare_common(topics.TORQUE_CONTROLLER, "torque",
                            "topic: run on each joint_states message; direct: called in-process by the "
                            "plant/hardware node it is composed with")

        v = self._values()
        self.impedance_law = ImpedanceController(ImpedanceGains.create(v["stiffness"], v["damping"], n=n),
                                                 make_gravity(self.system.gravity))
        self.signal = self._signal(v)
        self.chain = SignalChain(self.signal, n)
        self.q_d = np.asarray(v["q_d"], dtype=float)
        self.names = list(v["joint_names"])
        self._writer = JointStateWriter(self.names)
        self._setpoints: list[tuple[int, int, np.ndarray]] = []  # (stamp, arrival order, value)
        self._arrivals = 0
        self.counts.update({"tau_d": 0, "rejected_q_d": 0, "setpoints": 0})
        scen_file = self.get_parameter("scenario_file").value
        if scen_file:
            scen = load_scenario(resolve_config(scen_file, "scenarios"), n)
            self.q_d = scen.q0.copy()  # before its first step the scenario holds q_d = q0
            for ns, val in scen.q_d_events():
                self._add_setpoint(ns, val)
        peer_fqn = topics.fqn(v["peer"], self.get_namespace())
        self.peer = PeerGains(self, peer_fqn, TORQUE_PARAM_KEYS, torque_to_params(ctl.torque), self._on_peer_change)
        self.torque_gains = ctl.torque
        self.verdict = check_gains(self.actuator, self.impedance_law.gains, self.torque_gains,
                                   v["allow_unsafe_gains"])
        if not self.verdict.accepted:
            raise ConfigError("impedance", self.verdict.reason)
        self._pending: tuple[ImpedanceGains | None, SignalChainParams | None] = (None, None)
        self._primed = False
        self._last_stamp = -1
        self._last_msg: JointState | None = None

        q = qos.control(bool(v["qos_reliable"]))
        qp = qos.control_pub(bool(v["qos_reliable"]))
        self.pub = self.create_publisher(JointState, topics.TAU_D, qp)
        if v["trigger"] == "topic":
            self.create_subscription(JointState, topics.JOINT_STATES, self._on_state, q)
        self.create_subscription(JointState, topics.Q_D, self._on_q_d, qos.SETPOINT)
        self.start_common()
        self.get_logger().info(f"impedance law (6) ready: {self.verdict.reason}")

    # -- parameters ----------------------------------------------------------------------------
    def _values(self, override: Sequence[Parameter] = ()) -> dict[str, Any]:
        names = ("stiffness", "damping", "q_d", "q_d_limit", "rate_hz", "encoder_resolution", "allow_unsafe_gains",
                 "peer", "joint_names", "qos_reliable", "trigger") + FILTER_KEYS
        v = {k: self.get_parameter(k).value for k in names}
        v.update({p.name: p.value for p in override})
        return v

    @staticmethod
    def _signal(v: dict[str, Any]) -> SignalChainParams:
        return SignalChainParams(rate_hz=float(v["rate_hz"]), encoder_resolution=float(v["encoder_resolution"]),
                                 **{k: (float(v[k]) if float(v[k]) > 0.0 else None) for k in FILTER_KEYS})

    def _on_set_parameters(self, params: Sequence[Parameter]):
        names = {p.name for p in params}
        if not names & TUNABLE:
            return accept()
        v = self._values(params)
        try:
            gains = ImpedanceGains.create(v["stiffness"], v["damping"], n=self.n)
            signal = self._signal(v)
            q_d = np.asarray(v["q_d"], dtype=float)
            if q_d.shape != (self.n,) or not np.all(np.isfinite(q_d)) or np.any(np.abs(q_d) > v["q_d_limit"]):
                raise ConfigError("q_d", f"expected {self.n} finite values within +-{v['q_d_limit']:g} rad, "
                                         f"got {list(v['q_d'])}")
        except ConfigError as exc:
            return reject(f"rejected: {exc}".replace("impedance.K_p", "stiffness").replace("impedance.K_d", "damping"))
        verdict = check_gains(self.actuator, gains, self.torque_gains, bool(v["allow_unsafe_gains"]))
        if not verdict.accepted:
            return reject(verdict.reason)
        if verdict.unsafe:
            self.get_logger().warning(verdict.reason)
        self.verdict = verdict
        self._pending = (gains, signal)
        if "q_d" in names:
            self.q_d = q_d
        return accept()

    def _on_peer_change(self, values: dict[str, Any]) -> None:
        try:
            tg = torque_from_params(values, self.actuator)
        except (ConfigError, KeyError) as exc:
            self.get_logger().error(f"peer gains unusable: {exc}")
            return
        self.torque_gains = tg
        gains = self._pending[0] or self.impedance_law.gains
        self.set_combined_verdict(check_gains(self.actuator, gains, tg,
                                              bool(self.get_parameter("allow_unsafe_gains").value)))

    # -- cycle -----------------------------------------------------------------------------------
    def _on_q_d(self, msg: JointState) -> None:
        try:
            sp = TimedSetpoint.from_msg(msg, self.n, "position", limit=float(self.get_parameter("q_d_limit").value))
        except MessageError as exc:
            self.counts["rejected_q_d"] += 1
            self.get_logger().warning(f"q_d set-point refused: {exc}", throttle_duration_sec=1.0)
            return
        self._add_setpoint(sp.stamp_ns, sp.value)

    def _add_setpoint(self, stamp_ns: int, value: np.ndarray) -> None:
        self._arrivals += 1
        bisect.insort(self._setpoints, (stamp_ns, self._arrivals, np.asarray(value, dtype=float)))
        self.counts["setpoints"] += 1

    def _q_d_at(self, stamp_ns: int) -> np.ndarray:
        while self._setpoints and self._setpoints[0][0] <= stamp_ns:
            self.q_d = self._setpoints.pop(0)[2]
        return self.q_d

    def _on_state(self, msg: JointState) -> None:
        st, restarted = self.admit_state(msg, self._last_stamp, self._last_msg, self.pub)
        if st is None:
            return
        if restarted:
            self._primed = False
        self.cycle(st)

    def cycle(self, st: LinkState) -> DesiredTorque:
        """One cycle of (6) for a validated, new link state: publish and return tau_d.

        Called by the ``joint_states`` callback, or directly by a plant/hardware node
        composed in the same process (``trigger: direct``)."""
        self._last_stamp = st.stamp_ns
        t0 = time.perf_counter_ns()
        gains, signal = self._pending
        if gains is not None:
            self.impedance_law.set_gains(gains)
        if signal is not None and signal != self.signal:
            self.chain.set_params(signal)
            self.signal = signal
        self._pending = (None, None)
        zero = np.zeros(self.n)
        q_m, th_m, tj_m = self.chain.measure(st.q, zero, st.tau_j)
        if not self._primed:
            self.chain.reset(q_m, th_m, tj_m)
            self._primed = True
        est = self.chain.update(q_m, th_m, tj_m)
        q_d = self._q_d_at(st.stamp_ns)
        law = self.impedance_law
        if self.enabled:
            tau_d = law.tau_d(est.q, est.qdot, q_d)
            tau_d_dot = law.tau_d_dot(est.q, est.qdot, est.qddot)
        else:
            tau_d, tau_d_dot = zero, zero
        out = DesiredTorque(st.stamp_ns, tau_d, tau_d_dot, q_d)
        self._last_msg = self._writer.fill(st.stamp_ns, q_d, tau_d_dot, tau_d)
        self.pub.publish(self._last_msg)
        self.counts["tau_d"] += 1
        self.rate.tick()
        self.compute_time.add((time.perf_counter_ns() - t0) * 1e-9)
        return out

    # -- services and diagnostics -----------------------------------------------------------------
    def on_enable(self) -> str:
        self.enabled = True
        return "enabled"

    def on_disable(self) -> str:
        self.enabled = False
        return "disabled: publishing tau_d = 0 (safe torque off)"

    def on_reset(self) -> str:
        self._primed = False
        return "signal chain re-initialised (the impedance law has no integrator)"

    def diagnostic_values(self) -> dict[str, Any]:
        g = self.impedance_law.gains
        return {"stiffness": g.K_p.tolist(), "damping": g.K_d.tolist(), "q_d": self.q_d.tolist()}


def main(args: Sequence[str] | None = None) -> int:
    return main_for(ImpedanceControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
