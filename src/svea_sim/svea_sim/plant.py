"""Flexible-joint robot plant (3)-(5): N decoupled joints, or N joints whose links are
one rigid-body tree (a URDF).

    M(q) qddot + C(q, qdot) qdot + D_l qdot = tau_j - tau_g(q) + tau_ext + tau_env(q, qdot)   (3)
    B thetaddot + tau_j = tau_m - tau_f(thetadot)                                            (4)
    tau_j = K_j (theta - q) + D_j (thetadot - qdot)                                          (5)

with motor-side friction tau_f = F_c tanh(thetadot / v_c) + D_m thetadot (the
Coulomb and viscous friction of Table II, regularised for a fixed-step solver; the
bench model adds a Stribeck term, :mod:`svea_sim.bench_model`)
and an environment torque tau_env from a (unilateral or bilateral) spring-damper.

``plant.link_dynamics`` selects the link side:

* ``decoupled`` (default): M diagonal, C(q, qdot) = 0, each joint an independent single
  link (the test bench); gravity none or a pendulum per joint.  The integrator
  (:meth:`FJRPlant.advance`) runs one joint at a time in float arithmetic
  (:func:`joint_stepper`): for a handful of independent joints that is several times
  cheaper than numpy on arrays of one element, whose per-operation overhead dominates.
* ``urdf``: M(q), C(q, qdot) qdot and tau_g(q) of the robot description's links
  (:class:`~svea_control.core.rigid_body.RigidBodyModel`, Pinocchio's ``aba``); the motor
  side (4), the elasticity (5), the friction, the end stops and the saturation stay per
  joint.  RK4 on the whole state (the coupling acts at every stage), in floats per joint
  around one ``aba`` call per stage (:func:`coupled_stepper`).

The array methods (:meth:`FJRPlant.derivative` and friends) evaluate the same
right-hand side for the ideal-mode loop and the analysis; a test holds the two equal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

if TYPE_CHECKING:
    from svea_control.core.config import SystemConfig

from svea_control.core import ActuatorParams, ConfigError, GravityModel, NoGravity, PendulumGravity
from svea_control.core.gravity import UrdfGravity
from svea_control.core.params import as_joint_array, check_range, require_keys
from svea_control.core.rigid_body import RigidBodyModel, rigid_body_model

from .bench_model import BenchParams

Q, QDOT, THETA, THETADOT = range(4)
"""Row indices of the plant state array of shape (4, N)."""


@dataclass(frozen=True)
class Environment:
    """Spring-damper environment at ``position``.

    ``side = +1`` touches when q > position (an upper end stop), ``-1`` when
    q < position.  Unilateral contact only pushes; ``bilateral`` is a spring the
    link is attached to (the interconnection of Fig. 4 with a linear spring).
    Zero stiffness means no environment.
    """

    position: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    side: np.ndarray
    bilateral: bool = False

    @classmethod
    def create(cls, n: int, position: Any = 0.0, stiffness: Any = 0.0, damping: Any = 0.0,
               side: str = "upper", bilateral: bool = False, prefix: str = "plant.end_stop") -> "Environment":
        pos = as_joint_array(f"{prefix}.position", position, n)
        k = as_joint_array(f"{prefix}.stiffness", stiffness, n)
        d = as_joint_array(f"{prefix}.damping", damping, n)
        check_range(f"{prefix}.stiffness", k, ge=0.0)
        check_range(f"{prefix}.damping", d, ge=0.0)
        if side not in ("upper", "lower"):
            raise ConfigError(f"{prefix}.side", f"expected 'upper' or 'lower', got {side!r}")
        if not isinstance(bilateral, bool):
            raise ConfigError(f"{prefix}.bilateral", f"expected true/false, got {bilateral!r}")
        sgn = np.full(n, 1.0 if side == "upper" else -1.0)
        return cls(pos, k, d, sgn, bilateral)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_damped", bool(np.any(self.damping > 0.0)))  # evaluated once, not per call

    def torque(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """tau_env acting on the link."""
        if self.bilateral:
            return -self.stiffness * (q - self.position) - self.damping * qdot
        # unilateral: acts only while penetrating, and the damper never makes it pull
        pen = np.maximum((q - self.position) * self.side, 0.0)
        f = -self.stiffness * pen
        if self._damped:
            f = np.minimum(f - self.damping * (qdot * self.side) * (pen > 0.0), 0.0)
        return f * self.side

    def energy(self, q: np.ndarray) -> np.ndarray:
        """Energy stored in the environment's spring (its damper only dissipates)."""
        if self.bilateral:
            return 0.5 * self.stiffness * (q - self.position) ** 2
        pen = np.maximum((q - self.position) * self.side, 0.0)
        return 0.5 * self.stiffness * pen ** 2

    def in_contact(self, q: np.ndarray) -> np.ndarray:
        return (q - self.position) * self.side > 0.0


LINK_DYNAMICS = ("decoupled", "urdf")


@dataclass(frozen=True)
class PlantParams:
    """Everything the plant needs beyond the actuator: link inertia M, link viscous
    friction D_l, motor Coulomb F_c (regularised over v_c) and viscous D_m friction, the
    environment, and the rigid-body links (``links``, None: decoupled joints).

    With ``links``, M is not the plant's inertia (that is M(q)) but the smallest inertia
    each joint meets at q = 0, 1 / (M(0)^-1)_ii (the other joints free): what sets the
    fastest joint resonance, for the choice of the RK4 step."""

    M: np.ndarray
    D_l: np.ndarray
    F_c: np.ndarray
    D_m: np.ndarray
    v_c: float
    environment: Environment
    links: RigidBodyModel | None = None

    @classmethod
    def from_system(cls, system: "SystemConfig") -> "PlantParams":
        """The ``plant`` section of a loaded system, with its robot description and gravity
        for ``link_dynamics: urdf``."""
        g = system.gravity.g if system.gravity.model == "urdf" else 0.0
        if system.gravity.model == "pendulum" and system.plant.get("link_dynamics") == "urdf":
            raise ConfigError("gravity.model", "pendulum is a per-joint model; the coupled links "
                                               "(plant.link_dynamics: urdf) take tau_g from the robot "
                                               "description: use gravity model urdf (or none)")
        return cls.from_dict(system.plant, system.n, description=system.robot_description,
                             joint_names=system.joint_names, g=g)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], n: int, *, description: str | Path | None = None,
                  joint_names: Sequence[str] = (), g: float = 0.0) -> "PlantParams":
        """Validate the ``plant`` section of a system file (``description``, ``joint_names``
        and ``g``: the system's, for ``link_dynamics: urdf``)."""
        require_keys("plant", d, ("M", "D_l", "motor_coulomb", "motor_viscous", "coulomb_velocity",
                                  "end_stop", "link_dynamics"))
        kind = d.get("link_dynamics", "decoupled")
        if kind not in LINK_DYNAMICS:
            raise ConfigError("plant.link_dynamics", f"expected one of {', '.join(LINK_DYNAMICS)}, got {kind!r}")
        links: RigidBodyModel | None = None
        if kind == "urdf":
            if "M" in d:
                raise ConfigError("plant.M", "link_dynamics urdf takes the link inertias from the robot "
                                             "description: remove M")
            if description is None:
                raise ConfigError("plant.link_dynamics", "urdf needs the system's robot_description")
            links = rigid_body_model(description, joint_names, g)
            if links.n != n:
                raise ConfigError("plant.link_dynamics", f"{links.n} joints in the description, {n} in the system")
            M = 1.0 / np.diag(np.linalg.inv(links.mass_matrix(np.zeros(n))))
        else:
            if "M" not in d:
                raise ConfigError("plant.M", "missing")
            M = as_joint_array("plant.M", d["M"], n)
        check_range("plant.M", M, gt=0.0)
        D_l = as_joint_array("plant.D_l", d.get("D_l", 0.0), n)
        F_c = as_joint_array("plant.motor_coulomb", d.get("motor_coulomb", 0.0), n)
        D_m = as_joint_array("plant.motor_viscous", d.get("motor_viscous", 0.0), n)
        for name, a in (("plant.D_l", D_l), ("plant.motor_coulomb", F_c), ("plant.motor_viscous", D_m)):
            check_range(name, a, ge=0.0)
        v_c = d.get("coulomb_velocity", 1e-3)
        if isinstance(v_c, bool) or not isinstance(v_c, (int, float)) or not math.isfinite(v_c) or v_c <= 0:
            raise ConfigError("plant.coulomb_velocity", f"must be a finite number > 0, got {v_c!r}")
        es = d.get("end_stop", {}) or {}
        if not isinstance(es, Mapping):
            raise ConfigError("plant.end_stop", "expected a mapping")
        require_keys("plant.end_stop", es, ("position", "stiffness", "damping", "side", "bilateral"))
        env = Environment.create(n, **dict(es))
        return cls(M, D_l, F_c, D_m, float(v_c), env, links)


JointStates = list[tuple[float, float, float, float]]
"""The plant state as one ``(q, qdot, theta, thetadot)`` per joint."""

StepFn = Callable[..., tuple[float, float, float, float]]
"""``step(q, qdot, theta, thetadot, tau_m, tau_ext, h, m, du=0.0, e_half=1.0)``: ``m`` RK4
steps of ``h``; the motor torque is ``tau_m + du exp(-t / T_c)`` at time t into the steps
(a current loop's first-order lag, ``e_half = exp(-h / (2 T_c))``; ``du = 0``: tau_m held)."""


def joint_stepper(K_j: float, D_j: float, B: float, M: float, D_l: float, F_c: float, D_m: float,
                  v_c: float, stop_position: float, stop_stiffness: float, stop_damping: float,
                  stop_side: float, bilateral: bool, mgl: float = 0.0, F_s: float | None = None,
                  v_s: float = 0.01) -> StepFn:
    """RK4 on (3)-(5) for one joint, in floats, with tau_ext held (zero-order hold) and
    tau_m held or following a current loop's lag (solved exactly at the stage times).

    The right-hand side is :meth:`FJRPlant.derivative`'s, term for term and in the same
    order of operations (so the two agree to the rounding of tanh and sin):
    tau_j (5), tau_env of :class:`Environment`, the pendulum tau_g = mgl sin q,
    qddot from (3), and thetaddot from (4) with the regularised Coulomb and viscous
    motor friction, plus the Stribeck term of the bench model when ``F_s`` is given
    (:mod:`svea_sim.bench_model`)."""
    stribeck = F_s is not None
    dF = (F_s - F_c) if F_s is not None else 0.0
    coulomb = F_c > 0.0 or stribeck
    damped = stop_damping > 0.0
    contact = stop_stiffness > 0.0 or damped
    gravity = mgl != 0.0
    tanh, sin, exp = math.tanh, math.sin, math.exp

    def rhs(q: float, qd: float, th: float, thd: float, tau_m: float, tau_ext: float) -> tuple[float, float]:
        tj = K_j * (th - q) + D_j * (thd - qd)
        f = tj + tau_ext
        if contact:
            if bilateral:
                f = f + (-stop_stiffness * (q - stop_position) - stop_damping * qd)
            else:
                pen = (q - stop_position) * stop_side
                if pen > 0.0:
                    fe = -stop_stiffness * pen
                    if damped:
                        fe = min(fe - stop_damping * (qd * stop_side), 0.0)
                    f = f + fe * stop_side
        f = f - D_l * qd
        if gravity:
            f = f - mgl * sin(q)
        tau_f = D_m * thd
        if coulomb:
            if stribeck:
                r = thd / v_s
                tau_f = tau_f + (F_c + dF * exp(-(r * r))) * tanh(thd / v_c)
            else:
                tau_f = tau_f + F_c * tanh(thd / v_c)
        return f / M, (tau_m - tj - tau_f) / B

    def step(q: float, qd: float, th: float, thd: float, tau_m: float, tau_ext: float, h: float,
             m: int, du: float = 0.0, e_half: float = 1.0) -> tuple[float, float, float, float]:
        hh, h6 = 0.5 * h, h / 6.0
        u1 = u2 = u3 = tau_m
        lag = du != 0.0
        for _ in range(m):
            if lag:   # the lag at the step's start, middle and end
                u1 = tau_m + du
                du *= e_half
                u2 = tau_m + du
                du *= e_half
                u3 = tau_m + du
            a1, b1 = rhs(q, qd, th, thd, u1, tau_ext)
            v2, w2 = qd + hh * a1, thd + hh * b1
            a2, b2 = rhs(q + hh * qd, v2, th + hh * thd, w2, u2, tau_ext)
            v3, w3 = qd + hh * a2, thd + hh * b2
            a3, b3 = rhs(q + hh * v2, v3, th + hh * w2, w3, u2, tau_ext)
            v4, w4 = qd + h * a3, thd + h * b3
            a4, b4 = rhs(q + h * v3, v4, th + h * w3, w4, u3, tau_ext)
            q, qd, th, thd = (q + h6 * (qd + 2.0 * v2 + 2.0 * v3 + v4), qd + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
                              th + h6 * (thd + 2.0 * w2 + 2.0 * w3 + w4), thd + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4))
        return q, qd, th, thd

    return step


CoupledStepFn = Callable[..., "JointStates"]
"""``step(s, tau_m, tau_ext, h, m, du=None, e_half=None)`` on the states of all joints."""


def coupled_stepper(links: RigidBodyModel, K_j: Sequence[float], D_j: Sequence[float], B: Sequence[float],
                    D_l: Sequence[float], F_c: Sequence[float], D_m: Sequence[float], v_c: float,
                    environment: Environment, F_s: Sequence[float] | None = None, v_s: float = 0.01) -> CoupledStepFn:
    """RK4 on (3)-(5) with coupled links, in floats per joint around one forward-dynamics
    call per stage (``aba``): the per-joint terms (5), tau_env, the link friction and the
    motor side (4) cost a few float operations each, where numpy's per-operation overhead
    on arrays of N elements would dominate.  The right-hand side is
    :meth:`FJRPlant.derivative`'s, term for term and in the same order (a test holds the
    two equal); tau_ext held, tau_m held or following a current loop's lag as in
    :data:`StepFn`."""
    n = links.n
    r = range(n)
    Kj, Dj, Dl, Dm, Fc = (list(map(float, a)) for a in (K_j, D_j, D_l, D_m, F_c))
    Bi = [float(b) for b in B]
    stribeck = F_s is not None
    Fs = [float(x) for x in F_s] if F_s is not None else [0.0] * n
    coulomb = [fc > 0.0 or stribeck for fc in Fc]
    env = environment
    stops = [(j, float(env.position[j]), float(env.stiffness[j]), float(env.damping[j]), float(env.side[j]))
             for j in r if env.stiffness[j] > 0.0 or env.damping[j] > 0.0]
    bilateral = env.bilateral
    fd = links.forward_dynamics_raw()
    asarray, tanh, exp = np.asarray, math.tanh, math.exp

    def rhs(q: list[float], qd: list[float], th: list[float], thd: list[float], u: Sequence[float],
            te: Sequence[float]) -> tuple[list[float], list[float]]:
        tj = [k * (a - b) + d * (c - e) for k, d, a, b, c, e in zip(Kj, Dj, th, q, thd, qd)]
        f = [t + x for t, x in zip(tj, te)]
        for j, pos, k, dmp, side in stops:
            if bilateral:
                f[j] = f[j] + (-k * (q[j] - pos) - dmp * qd[j])
            else:
                pen = (q[j] - pos) * side
                if pen > 0.0:
                    fe = -k * pen
                    if dmp > 0.0:
                        fe = min(fe - dmp * (qd[j] * side), 0.0)
                    f[j] = f[j] + fe * side
        f = [x - dl * v for x, dl, v in zip(f, Dl, qd)]
        qdd = fd(asarray(q), asarray(qd), asarray(f)).tolist()
        thdd = []
        for j in r:
            w = thd[j]
            tf = Dm[j] * w
            if coulomb[j]:
                if stribeck:
                    rr = w / v_s
                    tf = tf + (Fc[j] + (Fs[j] - Fc[j]) * exp(-(rr * rr))) * tanh(w / v_c)
                else:
                    tf = tf + Fc[j] * tanh(w / v_c)
            thdd.append((u[j] - tj[j] - tf) / Bi[j])
        return qdd, thdd

    def axpy(x: list[float], c: float, v: list[float]) -> list[float]:
        """x + c v, element by element (an RK4 stage's state)."""
        return [a + c * b for a, b in zip(x, v)]

    def step(s: "JointStates", tau_m: Sequence[float], tau_ext: Sequence[float], h: float, m: int,
             du: Sequence[float] | None = None, e_half: Sequence[float] | None = None) -> "JointStates":
        q, qd, th, thd = (list(c) for c in zip(*s))
        hh, h6 = 0.5 * h, h / 6.0
        u1 = u2 = u3 = list(tau_m)
        d = list(du) if du is not None else None
        eh = list(e_half) if e_half is not None else None
        for _ in range(m):
            if d is not None and eh is not None:   # the lag at the step's start, middle and end
                u1 = [a + b for a, b in zip(tau_m, d)]
                d = [a * b for a, b in zip(d, eh)]
                u2 = [a + b for a, b in zip(tau_m, d)]
                d = [a * b for a, b in zip(d, eh)]
                u3 = [a + b for a, b in zip(tau_m, d)]
            a1, b1 = rhs(q, qd, th, thd, u1, tau_ext)
            v2, w2 = axpy(qd, hh, a1), axpy(thd, hh, b1)
            a2, b2 = rhs(axpy(q, hh, qd), v2, axpy(th, hh, thd), w2, u2, tau_ext)
            v3, w3 = axpy(qd, hh, a2), axpy(thd, hh, b2)
            a3, b3 = rhs(axpy(q, hh, v2), v3, axpy(th, hh, w2), w3, u2, tau_ext)
            v4, w4 = axpy(qd, h, a3), axpy(thd, h, b3)
            a4, b4 = rhs(axpy(q, h, v3), v4, axpy(th, h, w3), w4, u3, tau_ext)
            q = [x + h6 * (v + 2.0 * p + 2.0 * o + z) for x, v, p, o, z in zip(q, qd, v2, v3, v4)]
            th = [x + h6 * (v + 2.0 * p + 2.0 * o + z) for x, v, p, o, z in zip(th, thd, w2, w3, w4)]
            qd = [x + h6 * (a + 2.0 * b + 2.0 * c + e) for x, a, b, c, e in zip(qd, a1, a2, a3, a4)]
            thd = [x + h6 * (a + 2.0 * b + 2.0 * c + e) for x, a, b, c, e in zip(thd, b1, b2, b3, b4)]
        return list(zip(q, qd, th, thd))

    return step


class FJRPlant:
    """Right-hand side of (3)-(5) and its integrator; state x has shape (4, N)."""

    def __init__(self, actuator: ActuatorParams, params: PlantParams,
                 gravity: GravityModel | None = None, bench: BenchParams | None = None) -> None:
        if params.M.size != actuator.n:
            raise ConfigError("plant.M", f"{params.M.size} joints, actuator has {actuator.n}")
        self.actuator = actuator
        self.params = params
        #: the bench model (:mod:`svea_sim.bench_model`), None when it is off
        self.bench = bench if bench is not None and bench.enabled else None
        if self.bench is not None and self.bench.n != actuator.n:
            raise ConfigError("bench", f"{self.bench.n} joints, actuator has {actuator.n}")
        F_s = None if self.bench is None or self.bench.motor_static is None else self.bench.motor_static
        self._F_s = F_s
        self._v_s = 0.01 if self.bench is None else self.bench.stribeck_velocity
        self.n = actuator.n
        #: the coupled links (None: decoupled joints)
        self.links = params.links
        if self.links is not None:
            gravity = self._links_gravity(self.links, gravity)
        self.gravity: GravityModel = gravity if gravity is not None else NoGravity()
        self._gravity_on = not isinstance(self.gravity, NoGravity)
        self._coulomb_on = bool(np.any(params.F_c > 0.0)) or F_s is not None
        if self.links is not None:
            self.steppers: tuple[StepFn, ...] = ()
            a = actuator
            self._coupled = coupled_stepper(self.links, a.K_j, a.D_j, a.B, params.D_l, params.F_c, params.D_m,
                                            params.v_c, params.environment, F_s, self._v_s)
            return
        if isinstance(self.gravity, NoGravity):
            mgl = np.zeros(self.n)
        elif isinstance(self.gravity, PendulumGravity):
            mgl = np.broadcast_to(self.gravity.mgl, (self.n,))
        else:
            raise ConfigError("gravity", f"the decoupled plant integrates per-joint gravity only "
                                         f"(none or pendulum), got {type(self.gravity).__name__}")
        a, env = actuator, params.environment
        self.steppers: tuple[StepFn, ...] = tuple(
            joint_stepper(float(a.K_j[j]), float(a.D_j[j]), float(a.B[j]), float(params.M[j]), float(params.D_l[j]),
                          float(params.F_c[j]), float(params.D_m[j]), params.v_c, float(env.position[j]),
                          float(env.stiffness[j]), float(env.damping[j]), float(env.side[j]), env.bilateral,
                          float(mgl[j]), None if F_s is None else float(F_s[j]), self._v_s)
            for j in range(self.n))

    @staticmethod
    def _links_gravity(links: RigidBodyModel, gravity: GravityModel | None) -> GravityModel:
        """The coupled links' own tau_g; a given model must be that one (same file and g)."""
        if gravity is not None and not isinstance(gravity, NoGravity):
            if not isinstance(gravity, UrdfGravity):
                raise ConfigError("gravity", f"the coupled links take tau_g from their description, got "
                                             f"{type(gravity).__name__}: use gravity model urdf (or none)")
            m = gravity.model
            if m.urdf.resolve() != links.urdf.resolve() or m.g != links.g or m.joint_names != links.joint_names:
                raise ConfigError("gravity", f"the gravity model ({m.urdf.name}, g {m.g:g}) is not the links' "
                                             f"({links.urdf.name}, g {links.g:g})")
        elif gravity is not None and links.g != 0.0:
            raise ConfigError("gravity", f"the links have gravity g {links.g:g} and the given model none")
        return UrdfGravity(links) if links.g != 0.0 else NoGravity()

    def tau_j(self, x: np.ndarray) -> np.ndarray:
        """Joint torque (5)."""
        a = self.actuator
        return a.K_j * (x[THETA] - x[Q]) + a.D_j * (x[THETADOT] - x[QDOT])

    def link_acceleration(self, x: np.ndarray, tau_ext: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(qddot, tau_j) from (3) and (5); independent of tau_m."""
        p = self.params
        q, qdot = x[Q], x[QDOT]
        tj = self.tau_j(x)
        f = tj + tau_ext + p.environment.torque(q, qdot) - p.D_l * qdot
        if self.links is not None:   # M(q)^-1 (f - C(q, qdot) qdot - tau_g(q))
            return self.links.forward_dynamics(q, qdot, f), tj
        if self._gravity_on:
            f = f - self.gravity.tau_g(q)
        return f / p.M, tj

    def motor_acceleration(self, x: np.ndarray, tau_m: np.ndarray, tau_j: np.ndarray) -> np.ndarray:
        """thetaddot from (4) with motor friction."""
        p = self.params
        thetadot = x[THETADOT]
        tau_f = p.D_m * thetadot
        if self._coulomb_on:
            if self._F_s is not None:
                r = thetadot / self._v_s
                tau_f = tau_f + (p.F_c + (self._F_s - p.F_c) * np.exp(-(r * r))) * np.tanh(thetadot / p.v_c)
            else:
                tau_f = tau_f + p.F_c * np.tanh(thetadot / p.v_c)
        return (tau_m - tau_j - tau_f) / self.actuator.B

    def accelerations(self, x: np.ndarray, tau_m: np.ndarray, tau_ext: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(qddot, thetaddot, tau_j) for motor torque ``tau_m`` and external torque."""
        qddot, tj = self.link_acceleration(x, tau_ext)
        return qddot, self.motor_acceleration(x, tau_m, tj), tj

    def derivative(self, x: np.ndarray, tau_m: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
        qddot, tj = self.link_acceleration(x, tau_ext)
        dx = np.empty_like(x)  # row assignment: a third of the cost of np.array([...]) on 4 rows
        dx[Q] = x[QDOT]
        dx[QDOT] = qddot
        dx[THETA] = x[THETADOT]
        dx[THETADOT] = self.motor_acceleration(x, tau_m, tj)
        return dx

    def fastest_rate(self) -> float:
        """Largest |eigenvalue| scale of the plant [1/s]: joint and contact resonances,
        joint and contact damping, and the slope of the regularised Coulomb friction."""
        a, p = self.actuator, self.params
        env = p.environment
        inv_m = 1.0 / p.M + 1.0 / a.B
        rates = [np.sqrt(a.K_j * inv_m), a.D_j * inv_m, np.sqrt(env.stiffness / p.M), env.damping / p.M,
                 (p.D_m + (p.F_c if self._F_s is None else np.maximum(p.F_c, self._F_s)) / p.v_c) / a.B,
                 p.D_l / p.M]
        return float(max(np.max(r) for r in rates))

    def substeps_for(self, period: float, max_rate_step: float = 1.5) -> int:
        """RK4 sub-steps per control period so that h * fastest_rate <= ``max_rate_step``
        (RK4 is stable up to ~2.8; at 1.5 the main-scenario verdicts and bounce heights
        are those of 4 sub-steps to 0.1 mrad)."""
        return max(1, int(np.ceil(period * self.fastest_rate() / max_rate_step)))

    def rest_state(self, q0: np.ndarray) -> np.ndarray:
        """At rest at q0 with the joint torque balancing gravity (no initial transient)."""
        q0 = np.broadcast_to(np.asarray(q0, dtype=float), (self.n,))
        tg = self.gravity.tau_g(q0) - self.params.environment.torque(q0, np.zeros(self.n))
        theta0 = q0 + tg / self.actuator.K_j
        return np.stack([q0, np.zeros(self.n), theta0, np.zeros(self.n)])

    def advance(self, s: JointStates, tau_m: Sequence[float], tau_ext: Sequence[float], h: float, m: int,
                du: Sequence[float] | None = None, e_half: Sequence[float] | None = None) -> JointStates:
        """``m`` classical Runge-Kutta steps of ``h`` from the state ``s`` (one
        ``(q, qdot, theta, thetadot)`` per joint), tau_ext held (zero-order hold) and tau_m
        held, or following a current loop's lag when ``du`` and ``e_half`` are given (see
        :data:`StepFn`).  Decoupled joints: one float kernel per joint
        (:func:`joint_stepper`); coupled links: one float kernel for all joints around the links'
        forward dynamics (:func:`coupled_stepper`)."""
        if self.links is None:
            if du is None:
                return [st(*c, u, e, h, m) for st, c, u, e in zip(self.steppers, s, tau_m, tau_ext)]
            return [st(*c, u, e, h, m, d, eh) for st, c, u, e, d, eh in zip(self.steppers, s, tau_m, tau_ext, du, e_half)]
        return self._coupled(s, tau_m, tau_ext, h, m, du, e_half)

    def step(self, x: np.ndarray, tau_m: np.ndarray, tau_ext: np.ndarray, h: float, m: int = 1) -> np.ndarray:
        """``m`` classical Runge-Kutta steps of ``h`` with tau_m and tau_ext held (zero-order
        hold) (:meth:`advance`); a new (4, N) array."""
        return np.array(self.advance(np.asarray(x, dtype=float).T.tolist(), np.asarray(tau_m, dtype=float).tolist(),
                                     np.asarray(tau_ext, dtype=float).tolist(), h, m)).T

    def rk4(self, x: np.ndarray, tau_m: np.ndarray, tau_ext: np.ndarray, h: float) -> np.ndarray:
        """One classical Runge-Kutta step (:meth:`step` with m = 1)."""
        return self.step(x, tau_m, tau_ext, h, 1)

    def energy(self, x: np.ndarray) -> float:
        """The stored energy [J]: the links' and motors' kinetic energy, the joint springs,
        the environment's spring and the links' gravity potential (decoupled: the pendulum's
        mgl (1 - cos q); coupled: the description's, zero with the arm hanging at q = 0 only
        if the description puts it so).  Without friction, damping, tau_m and tau_ext it is
        constant along the plant's motion."""
        a, p = self.actuator, self.params
        q, qd, th, thd = x[Q], x[QDOT], x[THETA], x[THETADOT]
        e = float(np.sum(0.5 * a.B * thd ** 2 + 0.5 * a.K_j * (th - q) ** 2 + p.environment.energy(q)))
        if self.links is not None:
            return e + self.links.kinetic_energy(q, qd) + (self.links.potential_energy(q) if self.links.g else 0.0)
        e += float(np.sum(0.5 * p.M * qd ** 2))
        if isinstance(self.gravity, PendulumGravity):
            e += float(np.sum(self.gravity.mgl * (1.0 - np.cos(q))))
        return e
