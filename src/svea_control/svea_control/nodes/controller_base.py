"""What the torque and impedance nodes share: the config files and read-only
hardware parameters, the common parameters, the enable / disable / reset
services, the passivity-guard state and the diagnostics."""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from svea_msgs_py import qos, topics
from svea_msgs_py.convert import LinkState, MessageError

from ..core.config import load_controller, load_system, resolve_config
from ..core.guard import GuardVerdict, SampledGuard
from ..core.params import ActuatorParams, ConfigError
from ..core.sampled import Link
from ..timing import LatencyWindow, RateMeter
from .common import declare, diagnostics_msg, print_summary, status
from .lifecycle import SUCCESS, ManagedNode, bring_up, declare_autostart, lifecycle_state


RESTART_JUMP_NS = 500_000_000
"""A state stamp this far behind the last answered one means the plant restarted."""


class ControllerNode(ManagedNode):
    """Base of the controller nodes.

    Subclasses declare their own parameters between ``__init__`` and
    :meth:`declare_common`, set ``counts`` and ``verdict``, and implement
    :meth:`on_enable`, :meth:`on_disable`, :meth:`on_reset`,
    :meth:`diagnostic_values` and ``_on_set_parameters``; they call
    :meth:`start_common` last.

    Lifecycle: built at construction (configs loaded, gains checked), so *configure*
    has nothing left to do; *activate* enables the law (the ``~/enable`` of before),
    *deactivate* disables it (zero output, filters kept warm), *cleanup* leaves it
    disabled.  While not active the node still answers every state, with zero.
    """

    def __init__(self, name: str, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", topics.NAMESPACE)
        super().__init__(name, **kwargs)
        declare(self, "executor", "events", "executor: events or single", read_only=True)
        self._autostart = declare_autostart(self)
        self.transition_error = ""
        sys_file = declare(self, "system_file", "table2_svea", "system YAML (path or name under config/systems)",
                           read_only=True)
        ctl_file = declare(self, "controller_file", "sim_svea_tc_df",
                           "controller YAML (path or name under config/controllers): defaults of the gains",
                           read_only=True)
        self.system = load_system(resolve_config(sys_file, "systems"))
        self.actuator = self._declare_hardware()
        self.n = self.actuator.n
        self.ctl = load_controller(resolve_config(ctl_file, "controllers"), self.actuator)
        self.enabled = True
        self.verdict: GuardVerdict | None = None
        self.combined_violation = False
        self.counts: dict[str, int] = {"rejected_state": 0, "stale_state": 0, "restarts": 0}
        self.compute_time = LatencyWindow(5000)
        self.rate = RateMeter()

    def _declare_hardware(self) -> ActuatorParams:
        """The actuator of the system file as read-only parameters."""
        a = self.system.actuator
        vals = {}
        for name, arr, desc in (("B", a.B, "motor inertia, link side [kg m^2]"),
                                ("K_j", a.K_j, "joint stiffness [Nm/rad]"),
                                ("D_j", a.D_j, "joint viscosity [Nm s/rad] (0: SEA)"),
                                ("tau_m_max", a.tau_m_max, "motor torque limit [Nm]")):
            vals[name] = declare(self, name, arr.tolist(), desc + " (hardware, read-only)", read_only=True)
        return ActuatorParams.create(vals["B"], vals["K_j"], vals["D_j"], vals["tau_m_max"], n=self.system.n)

    def declare_common(self, peer: str, peer_role: str, trigger_help: str) -> None:
        """Parameters every controller node has."""
        declare(self, "allow_unsafe_gains", False, "apply gain changes that violate the passivity condition")
        declare(self, "peer", peer, f"{peer_role} node whose gains the passivity guard uses", read_only=True)
        declare(self, "trigger", "topic", trigger_help, read_only=True)
        declare(self, "joint_names", topics.joint_names(self.n), "joint names", read_only=True)
        declare(self, "qos_reliable", True, "reliable (true) or best-effort cyclic topics", read_only=True)
        self.guard_spec = self._declare_sampled_guard()

    def _declare_sampled_guard(self) -> SampledGuard | None:
        """The sampled check of the passivity guard (core/sampled.py): its rate, delay,
        link and environment bound, from parameters (the link from the system file)."""
        plant = self.system.plant or {}
        on = declare(self, "sampled_guard", True, "also refuse gains whose sampled loop (rate_hz, "
                     "guard_delay_cycles) is unstable against a spring up to guard_K_e_max and a damper up to "
                     "guard_D_e_max on the link", read_only=True)
        delay = declare(self, "guard_delay_cycles", -1, "cycles between a state and the application of its command "
                        "that the sampled guard assumes; -1: the deployment's (0 with trigger direct, where the "
                        "law answers within the joint's cycle; 1 otherwise)", lo=-1, hi=1000, integer=True,
                        read_only=True)
        K_e = declare(self, "guard_K_e_max", 1e4, "stiffest environment spring the sampled guard checks [Nm/rad]",
                      lo=0.0, hi=1e9, read_only=True)
        D_e = declare(self, "guard_D_e_max", 10.0, "largest environment damper the sampled guard checks [Nm s/rad]",
                      lo=0.0, hi=1e6, read_only=True)
        M = declare(self, "link_inertia", float(plant.get("M", 0.0)), "link inertia [kg m^2] (system file "
                    "plant.M; hardware, read-only)", lo=0.0, read_only=True)
        D_l = declare(self, "link_damping", float(plant.get("D_l", 0.0)), "link viscous friction [Nm s/rad] "
                      "(system file plant.D_l; hardware, read-only)", lo=0.0, read_only=True)
        D_m = declare(self, "motor_damping", float(plant.get("motor_viscous", 0.0)), "motor viscous friction "
                      "[Nm s/rad] (system file plant.motor_viscous; hardware, read-only)", lo=0.0, read_only=True)
        if not on:
            return None
        if not M > 0.0:
            raise ConfigError("link_inertia", "the sampled guard needs the link inertia: set link_inertia (or "
                              "plant.M in the system file), or turn sampled_guard off")
        if delay < 0:
            delay = 0 if self.get_parameter("trigger").value == "direct" else 1
        return SampledGuard(float(self.get_parameter("rate_hz").value), int(delay),
                            Link(M=float(M), D_l=float(D_l), D_m=float(D_m)), float(K_e), float(D_e))

    def start_common(self) -> None:
        """Diagnostics, services and the parameter guard (after the subclass is set up)."""
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_service(Trigger, topics.ENABLE, self._service(self.on_enable))
        self.create_service(Trigger, topics.DISABLE, self._service(self.on_disable))
        self.create_service(Trigger, topics.RESET_INTEGRATORS, self._service(self.on_reset))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0, self._publish_diagnostics)
        self.on_disable()    # unconfigured: zero output until activated
        if self._autostart:
            bring_up(self)

    # -- lifecycle ------------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.combined_violation:
            self.transition_error = "the combined gains violate the passivity condition (see /diagnostics)"
            self.get_logger().error(f"not activated: {self.transition_error}")
            return TransitionCallbackReturn.FAILURE
        self.on_enable_law()
        return SUCCESS

    def _safe_state(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Every transition out of active (and an error) leaves the law disabled."""
        self.on_disable()
        return SUCCESS

    on_deactivate = on_cleanup = on_shutdown = on_error = _safe_state

    @staticmethod
    def _service(hook):
        def handle(req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
            out = hook()
            res.success, res.message = out if isinstance(out, tuple) else (True, out)
            return res
        return handle

    # -- hooks -------------------------------------------------------------------------------
    def on_enable(self) -> tuple[bool, str]:
        """``~/enable``: refused unless active (activation is what enables the law) and
        while the combined gains violate the passivity condition."""
        state = lifecycle_state(self)
        if state != "active":
            return False, f"not enabled: the node is {state} (activate it: lifecycle transition 'activate')"
        if self.combined_violation:
            return False, "not enabled: the combined gains violate the passivity condition (see /diagnostics)"
        return True, self.on_enable_law()

    def on_enable_law(self) -> str:
        raise NotImplementedError

    def on_disable(self) -> str:
        raise NotImplementedError

    def on_reset(self) -> str:
        raise NotImplementedError

    def diagnostic_values(self) -> dict[str, Any]:
        return {}

    def warning(self) -> str:
        """A condition worth a WARN on /diagnostics ('' when none)."""
        return ""

    def _on_set_parameters(self, params):  # pragma: no cover - every subclass overrides
        raise NotImplementedError

    # -- input ------------------------------------------------------------------------------------
    def admit_state(self, msg: JointState, last_stamp: int, last_answer: JointState | None,
                    pub: Any) -> tuple[LinkState | None, bool]:
        """Validate a ``joint_states`` message and place its stamp.

        Returns ``(state, restarted)``: ``(None, False)`` for a malformed message
        (counted as rejected_state), a repeat of the last answered state (the answer
        is published again: it may have been lost) or an older one (counted as
        stale_state); ``restarted`` is True when the stamp jumped back by more than
        :data:`RESTART_JUMP_NS` -- the plant restarted and the node must start over.
        """
        try:
            st = LinkState.from_msg(msg, self.n)
        except MessageError as exc:
            self.counts["rejected_state"] += 1
            self.get_logger().warning(f"joint_states refused: {exc}", throttle_duration_sec=1.0)
            return None, False
        if st.stamp_ns > last_stamp:
            return st, False
        if st.stamp_ns == last_stamp:
            if last_answer is not None:
                pub.publish(last_answer)
            return None, False
        if last_stamp - st.stamp_ns < RESTART_JUMP_NS:
            self.counts["stale_state"] += 1
            return None, False
        self.get_logger().warning(f"state stamp went back to {st.stamp_ns * 1e-9:.3f} s: plant restarted, "
                                  "starting over")
        self.counts["restarts"] += 1
        return st, True

    # -- passivity guard state ----------------------------------------------------------------------
    def set_combined_verdict(self, v: GuardVerdict) -> None:
        """Record the verdict on the combined gains after the peer changed its own."""
        self.verdict = v
        self.combined_violation = not v.accepted
        if self.combined_violation:
            self.get_logger().error(f"combined gains violate the passivity condition: {v.reason}")

    # -- diagnostics --------------------------------------------------------------------------------
    def diagnostics(self) -> DiagnosticStatus:
        v = self.verdict
        level, msg = DiagnosticStatus.OK, "running" if self.enabled else "disabled (safe torque off)"
        if self.combined_violation:
            level, msg = DiagnosticStatus.ERROR, "gains violate the passivity condition"
        elif v is not None and v.unsafe:
            level, msg = DiagnosticStatus.WARN, "gains violate the passivity condition (allowed)"
        elif self.warning():
            level, msg = DiagnosticStatus.WARN, self.warning()
        vals = {**self.diagnostic_values(), "lifecycle": lifecycle_state(self), "enabled": self.enabled,
                "loop_rate_hz": self.rate.read(),
                **self.compute_time.percentiles_named("compute"),
                "passivity_margin": v.margin if v is not None and math.isfinite(v.margin) else float("nan"),
                "sampled_decay_rate": v.sampled_decay_rate if v is not None else float("nan"),
                "guard_delay_cycles": self.guard_spec.delay_cycles if self.guard_spec is not None else -1,
                "passivity": v.reason if v is not None else "", "combined_condition_violated": self.combined_violation,
                **self.counts}
        return status(self, level, msg, vals)

    def _publish_diagnostics(self) -> None:
        self.pub_diag.publish(diagnostics_msg(self, [self.diagnostics()]))

    def close(self) -> None:
        """Print the final counters (before the node is destroyed)."""
        print_summary(self, {**self.compute_time.percentiles_named("compute"), **self.counts})
