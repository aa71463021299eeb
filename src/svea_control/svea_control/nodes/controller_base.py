"""What the torque and impedance nodes share: the config files and read-only
hardware parameters, the common parameters, the enable / disable / reset
services, the passivity-guard state and the diagnostics."""

from __future__ import annotations

import math
from functools import cached_property
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from svea_msgs_py import qos, topics
from svea_msgs_py.convert import JointOrder, LinkState, MessageError

from rclpy.parameter import Parameter

from ..core.bench import BenchParams
from ..core.config import ControllerConfig, SystemConfig, load_controller, load_system, resolve_config
from ..core.guard import GuardVerdict, SampledGuard
from ..core.params import CUTOFFS, ActuatorParams, ConfigError, SignalChainParams
from ..core.sampled import Link
from ..timing import LatencyWindow, RateMeter
from .common import EXECUTOR, diagnostics_msg, print_summary, status, wall_timer
from .lifecycle import AUTOSTART, LIFECYCLE_SERVICES, SUCCESS, ManagedNode, bring_up, lifecycle_state
from .schema import Derived, Param, Schema, Service, Topic


RESTART_JUMP_NS = 500_000_000
"""A state stamp this far behind the last answered one means the plant restarted."""

class ControllerContext:
    """What the controllers' derived defaults are computed from: the system and controller
    files named by the parameters declared before them."""

    def __init__(self, values: dict[str, Any]) -> None:
        self.v = values

    @cached_property
    def system(self) -> SystemConfig:
        return load_system(resolve_config(self.v["system_file"], "systems"))

    @cached_property
    def actuator(self) -> ActuatorParams:
        v = self.v
        return ActuatorParams.create(v["B"], v["K_j"], v["D_j"], v["tau_m_max"], n=self.system.n)

    @cached_property
    def ctl(self) -> ControllerConfig:
        return load_controller(resolve_config(self.v["controller_file"], "controllers"), self.actuator)

    @property
    def n(self) -> int:
        return self.system.n

    @property
    def plant(self) -> dict[str, Any]:
        return self.system.plant or {}


def _hardware(name: str, attr: str, description: str, unit: str, lo_open: bool) -> Param:
    return Param(name, "double[]", Derived(f"system_file: actuator.{attr}",
                                           lambda c: getattr(c.system.actuator, attr).tolist()),
                 description + " (hardware)", unit=unit, lo=0.0, lo_open=lo_open, read_only=True, per_joint=True,
                 finite=attr != "tau_m_max")


CONTROLLER_HEAD: tuple[Param, ...] = (
    EXECUTOR,
    AUTOSTART,
    Param("system_file", "string", "table2_svea", "system YAML (path or name under config/systems)",
          read_only=True),
    Param("controller_file", "string", "sim_svea_tc_df",
          "controller YAML (path or name under config/controllers): defaults of the gains", read_only=True),
    _hardware("B", "B", "motor inertia, link side", "kg m^2", True),
    _hardware("K_j", "K_j", "joint stiffness", "Nm/rad", True),
    _hardware("D_j", "D_j", "joint viscosity (0: SEA)", "Nm s/rad", False),
    _hardware("tau_m_max", "tau_m_max", "motor torque limit", "Nm", True),
)
"""The parameters every controller declares first (files, then the hardware they give)."""


def _link_value(c: ControllerContext, key: str, param: str) -> float:
    """One value of the system file's plant section for the sampled guard's link model,
    which is the same for every joint: a list is taken when its values agree."""
    v = c.plant.get(key, 0.0)
    vals = v if isinstance(v, (list, tuple)) else [v]
    try:
        first = float(vals[0]) if vals else 0.0
        same = all(float(x) == first for x in vals)
    except (TypeError, ValueError):
        raise ConfigError(f"plant.{key}", f"expected a number or a list of numbers, got {v!r}") from None
    if not same:
        raise ConfigError(f"plant.{key}", f"the sampled guard checks one link for every joint, the joints differ "
                                          f"({list(vals)}): set {param} (or turn sampled_guard off)")
    return first


def _link_inertia(c: ControllerContext) -> list[float]:
    """The sampled guard's link inertia per joint: the system file's plant.M (one for every
    joint, or a list), or for coupled links the smallest M_jj(q) each joint meets over the
    description's range of motion (:meth:`RigidBodyModel.joint_inertia_bounds`)."""
    if c.plant.get("link_dynamics") == "urdf":
        from svea_control.core.rigid_body import rigid_body_model
        if c.system.robot_description is None:
            raise ConfigError("plant.link_dynamics", "urdf needs the system's robot_description")
        lo, _ = rigid_body_model(c.system.robot_description, c.system.joint_names, 0.0).joint_inertia_bounds()
        return [float(x) for x in lo]
    v = c.plant.get("M", 0.0)
    vals = v if isinstance(v, (list, tuple)) else [v] * c.n
    try:
        out = [float(x) for x in vals]
    except (TypeError, ValueError):
        raise ConfigError("plant.M", f"expected a number or a list of numbers, got {v!r}") from None
    if len(out) != c.n:
        raise ConfigError("plant.M", f"expected 1 or {c.n} values, got {len(out)}")
    return out


def controller_tail(peer: str, peer_role: str, trigger_help: str, triggers: tuple[str, ...]) -> tuple[Param, ...]:
    """The parameters every controller declares last: the guard, the peer, the wiring."""
    return (
        Param("allow_unsafe_gains", "bool", False, "apply gain changes that violate the passivity condition"),
        Param("peer", "string", peer, f"{peer_role} node whose gains the passivity guard uses", read_only=True),
        Param("trigger", "string", "topic", trigger_help, choices=triggers, read_only=True),
        Param("qos_reliable", "bool", True, "reliable (true) or best-effort cyclic topics", read_only=True),
        Param("sampled_guard", "bool", True, "also refuse gains whose sampled loop (rate_hz, guard_delay_cycles) "
              "is unstable against a spring up to guard_K_e_max and a damper up to guard_D_e_max on the link",
              read_only=True),
        Param("guard_delay_cycles", "int", -1, "cycles between a state and the application of its command that "
              "the sampled guard assumes; -1: the deployment's (0 with trigger direct, where the law answers "
              "within the joint's cycle; 1 otherwise)", lo=-1, hi=1000, read_only=True),
        Param("guard_signal_chain", "bool", True, "the sampled guard models the signal chain of Fig. 11 as this "
              "node's fc_* cut-offs set it, the controller file's for the others (backward differences through "
              "first-order low-passes; a cut-off change is checked too); false: the law reads exact signals",
              read_only=True),
        Param("guard_K_e_max", "double", 1e4, "stiffest environment spring the sampled guard checks", unit="Nm/rad",
              lo=0.0, hi=1e9, read_only=True),
        Param("guard_D_e_max", "double", 10.0, "largest environment damper the sampled guard checks",
              unit="Nm s/rad", lo=0.0, hi=1e6, read_only=True),
        Param("link_inertia", "double[]", Derived("system_file: plant.M, or with link_dynamics urdf the smallest "
                                                  "M_jj(q) of the robot description", _link_inertia),
              "the link inertia each joint sees (hardware)", unit="kg m^2", lo=0.0, read_only=True, per_joint=True),
        Param("link_damping", "double", Derived("system_file: plant.D_l",
                                                lambda c: _link_value(c, "D_l", "link_damping")),
              "link viscous friction (hardware)", unit="Nm s/rad", lo=0.0, read_only=True),
        Param("motor_damping", "double", Derived("system_file: plant.motor_viscous",
                                                 lambda c: _link_value(c, "motor_viscous", "motor_damping")),
              "motor viscous friction (hardware)", unit="Nm s/rad", lo=0.0, read_only=True),
    )


NYQUIST = Derived("rate_hz / 2", lambda c: 0.5 * float(c.v["rate_hz"]))


def _signal(key: str) -> Derived:
    return Derived(f"controller_file: signal.{key}", lambda c: getattr(c.ctl.signal, key))


FILTER_KEYS = CUTOFFS
"""The low-pass cut-offs of Fig. 11 [Hz] (0: none), parameters of both controllers."""


def chain_from_params(v: dict[str, Any], base: SignalChainParams | None = None) -> SignalChainParams:
    """The signal chain that flat parameters give (a cut-off of 0: no filter); a cut-off
    the node has no parameter for is ``base``'s (none without one)."""
    def fc(k: str) -> float | None:
        if k not in v:
            return getattr(base, k) if base is not None else None
        return float(v[k]) if float(v[k]) > 0.0 else None

    return SignalChainParams(rate_hz=float(v["rate_hz"]), encoder_resolution=float(v["encoder_resolution"]),
                             tau_j_resolution=float(v.get("tau_j_resolution", 0.0)),
                             **{k: fc(k) for k in FILTER_KEYS})


def signal_params(filters: tuple[str, ...], tau_j_resolution: bool) -> tuple[Param, ...]:
    """The Fig. 11 signal chain's parameters: rate, quantisation, the low-pass cut-offs."""
    out = [Param("rate_hz", "double", _signal("rate_hz"), "control rate (the joint's cycle)", unit="Hz", lo=1.0,
                 hi=20000.0, read_only=True),
           Param("encoder_resolution", "double", _signal("encoder_resolution"), "encoder quantisation", unit="rad",
                 lo=0.0, read_only=True)]
    if tau_j_resolution:
        out.append(Param("tau_j_resolution", "double", _signal("tau_j_resolution"), "torque sensor quantisation",
                         unit="Nm", lo=0.0, read_only=True))
    out += [Param(k, "double", Derived(f"controller_file: signal.{k}",
                                       lambda c, k=k: float(getattr(c.ctl.signal, k) or 0.0)),
                  f"low-pass cut-off of {k[3:]} (0: none)", unit="Hz", lo=0.0, hi=NYQUIST) for k in filters]
    return tuple(out)


CONTROLLER_SERVICES: tuple[Service, ...] = (
    Service("~/enable", "std_srvs/srv/Trigger", "enable the law (integrators reset); refused unless active and "
            "while the combined gains violate the passivity condition"),
    Service("~/disable", "std_srvs/srv/Trigger", "zero output (safe torque off)"),
    Service("~/reset_integrators", "std_srvs/srv/Trigger", "reset the controller states"),
    *LIFECYCLE_SERVICES,
)

CONTROLLER_LIFECYCLE: tuple[tuple[str, str], ...] = (
    ("configure", "nothing left to load (configs are read and checked at start)"),
    ("activate", "enable the law (integrators reset); fails while the combined gains violate the condition"),
    ("deactivate", "zero output, filters kept warm"),
    ("cleanup", "stays disabled"),
)

DIAGNOSTICS_PUB = Topic(topics.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "DIAGNOSTICS",
                        "status, counters, gains in force, passivity margin (1 Hz)")


class ControllerNode(ManagedNode):
    """Base of the controller nodes.

    Subclasses pass their :class:`~.schema.Schema` (:data:`CONTROLLER_HEAD`, their own
    parameters, :func:`controller_tail`), set ``counts`` and ``verdict``, and implement
    :meth:`on_enable`, :meth:`on_disable`, :meth:`on_reset`,
    :meth:`diagnostic_values` and ``_on_set_parameters``; they call
    :meth:`start_common` last.

    Lifecycle: built at construction (configs loaded, gains checked), so *configure*
    has nothing left to do; *activate* enables the law (as ``~/enable`` does),
    *deactivate* disables it (zero output, filters kept warm), *cleanup* leaves it
    disabled.  While not active the node still answers every state, with zero.
    """

    def __init__(self, name: str, schema: Schema, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", topics.NAMESPACE)
        super().__init__(name, **kwargs)
        self.schema = schema
        ctx = self.params_context = ControllerContext({})
        self.params = schema.declare(self, ctx, n=lambda c: c.n)
        self._autostart = bool(self.params["autostart"])
        self.transition_error = ""
        self.system, self.actuator, self.ctl = ctx.system, ctx.actuator, ctx.ctl
        self.n = self.actuator.n
        # the system's joints, by name: every message read is matched to them, every one written names them
        self.names = list(self.system.joint_names)
        self.order = JointOrder(self.names)
        self.guard_spec = self._sampled_guard(self.params)
        self.enabled = True
        self.verdict: GuardVerdict | None = None
        self.combined_violation = False
        self.counts: dict[str, int] = {"rejected_state": 0, "stale_state": 0, "restarts": 0}
        self.compute_time = LatencyWindow(5000)
        self.rate = RateMeter()

    def values(self, override: Sequence[Parameter] = ()) -> dict[str, Any]:
        """Every parameter in force, with ``override`` (a pending change) applied."""
        return self.schema.values(self, override)

    def check_change(self, params: Sequence[Parameter]) -> str | None:
        """The schema's verdict on a parameter change (type, bounds, one value per joint)."""
        return self.schema.check(params, self.n, self.params_context)

    def _sampled_guard(self, v: dict[str, Any]) -> SampledGuard | None:
        """The sampled check of the passivity guard (core/sampled.py): its rate, delay,
        link and environment bound, from parameters (the link from the system file), the
        linear effects of the system file's bench section, and this node's signal chain."""
        if not v["sampled_guard"]:
            return None
        if not all(m > 0.0 for m in v["link_inertia"]):
            raise ConfigError("link_inertia", "the sampled guard needs the link inertia of every joint: set "
                              "link_inertia (or plant.M in the system file), or turn sampled_guard off")
        delay = int(v["guard_delay_cycles"])
        if delay < 0:
            delay = 0 if v["trigger"] == "direct" else 1
        bench = BenchParams.from_dict(self.system.bench, self.system.n)   # the test bench's linear effects
        return SampledGuard(float(v["rate_hz"]), delay,
                            Link(M=tuple(float(m) for m in v["link_inertia"]), D_l=float(v["link_damping"]),
                                 D_m=float(v["motor_damping"])), float(v["guard_K_e_max"]), float(v["guard_D_e_max"]),
                            tuple(bench.linear(j) for j in range(self.system.n)),
                            chain_from_params(v, self.ctl.signal) if v["guard_signal_chain"] else None)

    def start_common(self) -> None:
        """Diagnostics, services and the parameter guard (after the subclass is set up)."""
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_service(Trigger, topics.ENABLE, self._service(self.on_enable))
        self.create_service(Trigger, topics.DISABLE, self._service(self.on_disable))
        self.create_service(Trigger, topics.RESET_INTEGRATORS, self._service(self.on_reset))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        wall_timer(self, 1.0, self._publish_diagnostics)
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
            st = LinkState.from_msg(msg, self.n, self.order)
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
