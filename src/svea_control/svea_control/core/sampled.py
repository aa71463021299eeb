"""The cascade (6) + torque law as it really runs: sampled, held, delayed.

The continuous conditions (25)-(27)/(39) and :func:`~.passivity.exact_check` judge the
loop at an infinite rate.  Sec. IV-C warns that delays and filters "may also threaten
passivity".  This module judges the loop as the stack runs it, per joint, gravity-free,
linear (no saturation):

* the law is evaluated at the samples t_k = k T on exact signals (the simulator's ideal
  sensing: q, qdot, qddot, theta, thetadot, tau_j and tau_j' = K_j (thetadot - qdot));
* the controller's own states advance as its discrete ``step`` advances them
  (exponential Euler with the law's ``step_weights``);
* tau_m computed from the state at t_k is applied ``delay`` whole periods later, and
  held over one period (zero-order hold).  ``delay`` = 0: applied over [t_k, t_k+T),
  as the composed deployment answers each state within its own cycle;
* the plant (3)-(5) between samples is exact (matrix exponential of its linear ODE);
* with a :class:`Bench`, the test bench's linear effects: a measurement delay, an
  actuation delay, the torque sensor's second-order response and the current loop's lag
  (the simulator's bench model, ``svea_sim.bench_model``, without its noise and friction);
* with a ``chain`` (:class:`~.params.SignalChainParams`), the signals of Fig. 11 as the
  control cycle computes them instead of exact ones: backward differences of the sampled
  q, theta and tau_j, each through its first-order low-pass, qddot_c the filtered
  difference of qdot_c (:class:`~.signals.SignalChain` without its quantisation).

The linear maps of the law are read off the law's own ``output`` and ``derivative``
(they are affine in state and signals), so there is one implementation of each law.

Two verdicts:

(a) :func:`closed_loop` -- stability against a linear spring K_e on a link of inertia M
    and viscous friction D_l: spectral radius of the one-period map below 1.

(b) :func:`port_check` -- passivity of the port (-qdot, tau_j - tau_g), independent of
    the environment.  The link is moved along q(t) = Re(a e^{jwt}); in periodic steady
    state the torque tau_j(t) contains the frequency w (and its aliases k w_s +- w).
    Only the component at w carries mean power with the motion, so the mean power the
    link puts into the port is 1/2 |qdot|^2 Re G(jw), with G(jw) = tau_j(w) / (-jw a)
    the port's (fundamental) frequency response.  The verdict is *passive* when the
    clamped-link torque loop is Schur stable (a steady state exists) and Re G(jw) >= 0
    for 0 < w < w_s / 2 (checked on a dense grid).  ``margin`` = min Re G / |G|, the
    cosine of the worst phase, as ``exact_check``'s ``pr_index``.

    What it guarantees: no sinusoidal link motion below the Nyquist frequency can draw
    net energy out of the actuator in steady state.  As T -> 0 it becomes the continuous
    positive-real test of (31).  What it does not: motions with content above Nyquist,
    or two frequencies that alias onto each other (w and w_s - w) combine power through
    the aliases; transients; saturation; quantisation; noise.  It is a
    necessary condition for the sampled loop's passivity, checked exactly per frequency,
    not a proof of it.  (a) with the environment at hand is the stronger statement for
    that environment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .gravity import NoGravity
from .impedance import ImpedanceController
from .params import ActuatorParams, ConfigError, ImpedanceGains, SignalChainParams, TorqueGains
from .signals import JointEstimate
from .torque import TorqueController, TorqueLoopInput, make_torque_controller

#: order of the signals the law reads at a sample (JointEstimate fields)
SIGNALS = ("q", "qdot", "qddot", "theta", "thetadot", "tau_j", "tau_j_dot")
N_GRID = 2000


def expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential (scaling and squaring of a Taylor series, numpy only)."""
    A = np.asarray(A, dtype=float)
    norm = float(np.abs(A).sum(axis=1).max()) if A.size else 0.0
    s = max(0, int(math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0)
    X = A / 2.0**s
    E = np.eye(A.shape[0])
    term = np.eye(A.shape[0])
    for k in range(1, 20):
        term = term @ X / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


@dataclass(frozen=True)
class LawMaps:
    """One joint's law, linearised at the samples (exact: the law is affine).

    x_{k+1} = F x_k + G s_k,  tau_m,k = C x_k + D s_k, with s_k the signals in
    :data:`SIGNALS` order and tau_d, tau_d' of (6) (gravity-free, q_d = 0) folded in.
    """

    F: np.ndarray
    G: np.ndarray
    C: np.ndarray
    D: np.ndarray


def _raw_maps(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains
               ) -> tuple[TorqueController, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The law's affine maps read off its ``output`` and ``derivative``, per joint:
    (controller, A_x (n, nx, nx), B_s (n, nx, 7), C (n, nx), D (n, 7)) with
    x' = A_x x + B_s s and tau_m = C x + D s (tau_d, tau_d' of (6) folded in, q_d = 0)."""
    ctrl: TorqueController = make_torque_controller(actuator, torque, NoGravity())
    imp = ImpedanceController(impedance, NoGravity())
    n, nx = actuator.n, ctrl.x.shape[0]
    zero = np.zeros(n)

    def evaluate(x: np.ndarray, sig: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        est = JointEstimate(**{k: sig.get(k, zero) for k in SIGNALS})
        tau_d = imp.tau_d(est.q, est.qdot, zero)
        inp = TorqueLoopInput(est, tau_d, imp.tau_d_dot(est.q, est.qdot, est.qddot))
        return ctrl.output(x, inp), ctrl.derivative(x, inp)

    x0 = np.zeros((nx, n))
    y0, d0 = evaluate(x0, {})
    C, Ax = np.zeros((n, nx)), np.zeros((n, nx, nx))
    for r in range(nx):
        x1 = x0.copy()
        x1[r] = 1.0
        y, d = evaluate(x1, {})
        C[:, r], Ax[:, :, r] = y - y0, (d - d0).T
    D, Bs = np.zeros((n, len(SIGNALS))), np.zeros((n, nx, len(SIGNALS)))
    for i, k in enumerate(SIGNALS):
        y, d = evaluate(x0, {k: np.ones(n)})
        D[:, i], Bs[:, :, i] = y - y0, (d - d0).T
    return ctrl, Ax, Bs, C, D


def law_maps(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
             dt: float) -> list[LawMaps]:
    """Per joint, the discrete law as ``step`` runs it at period ``dt``."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise ConfigError("rate_hz", f"the control period must be finite and > 0, got {dt}")
    ctrl, Ax, Bs, C, D = _raw_maps(actuator, impedance, torque)
    h = ctrl.step_weights(dt)          # (nx, n)
    nx = Ax.shape[1]
    out = []
    for j in range(actuator.n):
        H = np.diag(h[:, j])
        out.append(LawMaps(np.eye(nx) + H @ Ax[j], H @ Bs[j], C[j], D[j]))
    return out


def continuous_law_maps(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains) -> list[LawMaps]:
    """Per joint, the law at the continuous rate: x' = F x + G s, tau_m = C x + D s
    (``F``, ``G`` are the derivative maps here, not a one-period update)."""
    _, Ax, Bs, C, D = _raw_maps(actuator, impedance, torque)
    return [LawMaps(Ax[j], Bs[j], C[j], D[j]) for j in range(actuator.n)]


def continuous_closed_loop(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains, link: Link,
                           j: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) of the ideal continuous loop of joint ``j`` (exact signals, the law at every
    instant, as the simulator's ideal mode): z' = A z + b q_d with z = [q, qdot, theta,
    thetadot; controller states], the link (M, D_l) on the spring K_e and damper D_e."""
    law = continuous_law_maps(actuator, impedance, torque)[j]
    Ap, bp, S = _link_plant(actuator, j, link)
    nx = law.F.shape[0]
    A = np.zeros((4 + nx, 4 + nx))
    A[:4, :4] = Ap + np.outer(bp, law.D @ S)
    A[:4, 4:] = np.outer(bp, law.C)
    A[4:, :4] = law.G @ S
    A[4:, 4:] = law.F
    # q_d enters (6) as K_p q_d in tau_d: the law's response to q_d is minus that to q
    # through the tau_d path alone, i.e. its response to tau_d per unit times K_p
    y_td, d_td = _tau_d_response(actuator, impedance, torque, j)
    Kp = float(impedance.K_p[j])
    b = np.concatenate([bp * y_td * Kp, d_td * Kp])
    return A, b


def _tau_d_response(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
                    j: int) -> tuple[float, np.ndarray]:
    """d tau_m / d tau_d and d x' / d tau_d of joint ``j`` (at zero state and signals)."""
    ctrl: TorqueController = make_torque_controller(actuator, torque, NoGravity())
    zero = np.zeros(actuator.n)
    est = JointEstimate(*(zero for _ in SIGNALS))
    base = TorqueLoopInput(est, zero, zero)
    one = TorqueLoopInput(est, np.ones(actuator.n), zero)
    y = ctrl.output(ctrl.x, one) - ctrl.output(ctrl.x, base)
    d = ctrl.derivative(ctrl.x, one) - ctrl.derivative(ctrl.x, base)
    return float(y[j]), d[:, j]


def _joint(actuator: ActuatorParams, j: int) -> tuple[float, float, float]:
    return float(actuator.B[j]), float(actuator.K_j[j]), float(actuator.D_j[j])


def _zoh(A: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of x' = A x + b u with u held over ``dt``."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A, b
    E = expm(M * dt)
    return E[:n, :n], E[:n, n]


def check_rate(rate_hz: float) -> float:
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) or not (
            math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ConfigError("rate_hz", f"must be finite and > 0, got {rate_hz!r}")
    return float(rate_hz)


def check_delay(delay: int, name: str = "delay_cycles") -> int:
    if isinstance(delay, bool) or not isinstance(delay, (int, float, np.integer)) or int(delay) != delay \
            or delay < 0:
        raise ConfigError(name, f"must be a whole number of cycles >= 0, got {delay!r}")
    return int(delay)


def _nonneg(name: str, v: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0.0):
        raise ConfigError(name, f"must be finite and >= 0, got {v!r}")
    return float(v)


def _loop_matrix(Ad: np.ndarray, bd: np.ndarray, S: np.ndarray, law: LawMaps, delay: int) -> np.ndarray:
    """One-period map of [plant; controller; commands not yet applied].

    ``S`` maps the plant state to the sampled signals (rows in :data:`SIGNALS` order).
    """
    n_p, n_c, d = Ad.shape[0], law.F.shape[0], delay
    n = n_p + n_c + d
    tau_row = np.concatenate([law.D @ S, law.C, np.zeros(d)])     # tau_m,k from the state at k
    applied = tau_row if d == 0 else np.eye(n)[n - 1]            # the command applied over [t_k, t_k+1)
    Phi = np.zeros((n, n))
    Phi[:n_p, :n_p] = Ad
    Phi[:n_p] += np.outer(bd, applied)
    Phi[n_p:n_p + n_c, :n_p] = law.G @ S
    Phi[n_p:n_p + n_c, n_p:n_p + n_c] = law.F
    if d:
        Phi[n_p + n_c] = tau_row
        for i in range(1, d):
            Phi[n_p + n_c + i, n_p + n_c + i - 1] = 1.0
    return Phi


def spectral_radius(Phi: np.ndarray) -> float:
    return float(np.abs(np.linalg.eigvals(Phi)).max()) if Phi.size else 0.0


@dataclass(frozen=True)
class Link:
    """The link side of the sampled loop: inertia M, viscous friction D_l, and an
    environment spring K_e and damper D_e on it; D_m is the motor's viscous friction
    (physical, not part of the law; 0 in the paper's model (4)).

    ``M`` is one inertia for every joint, or a tuple of one per joint: on a coupled arm
    each joint sees its own (docs/theory.md, the coupled arm)."""

    M: float | tuple[float, ...] = 1.0
    D_l: float = 0.0
    K_e: float = 0.0
    D_e: float = 0.0
    D_m: float = 0.0

    def __post_init__(self) -> None:
        for m in (self.M if isinstance(self.M, tuple) else (self.M,)):
            if isinstance(m, bool) or not isinstance(m, (int, float)) or not (math.isfinite(m) and m > 0.0):
                raise ConfigError("M", f"the link inertia must be finite and > 0, got {self.M!r}")
        if isinstance(self.M, tuple) and not self.M:
            raise ConfigError("M", "no link inertia given")
        for name in ("D_l", "K_e", "D_e", "D_m"):
            _nonneg(name, getattr(self, name))

    def inertia(self, j: int) -> float:
        """The inertia joint ``j`` sees."""
        if not isinstance(self.M, tuple):
            return float(self.M)
        if len(self.M) == 1:
            return float(self.M[0])
        if j >= len(self.M):
            raise ConfigError("M", f"{len(self.M)} link inertias, no value for joint {j}")
        return float(self.M[j])


def _link_plant(actuator: ActuatorParams, j: int, link: Link) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, S) of the plant (3)-(5) of joint ``j`` on its link and environment:
    [q, qdot, theta, thetadot]' = A x + b tau_m, and S x the exact signals at a sample."""
    B, K, Dj = _joint(actuator, j)
    M, Dq = link.inertia(j), link.D_l + link.D_e
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-(K + link.K_e) / M, -(Dj + Dq) / M, K / M, Dj / M],
                  [0.0, 0.0, 0.0, 1.0],
                  [K / B, Dj / B, -K / B, -(Dj + link.D_m) / B]])
    S = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], A[1],
                  [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                  [-K, -Dj, K, Dj], [0.0, -K, 0.0, K]])
    return A, np.array([0.0, 0.0, 0.0, 1.0 / B]), S


@dataclass(frozen=True)
class Bench:
    """The linear effects of a test bench (the system file's ``bench:`` section, the
    simulator's bench model), for the sampled loop:

    * ``measurement_delay``: the law reads the signals of the state ``measurement_delay``
      periods old;
    * ``actuation_delay``: whole periods added to the check's ``delay``;
    * ``sensor_fn`` [Hz], ``sensor_zeta``: the torque sensor's second-order response
      tau_s'' = w^2 (tau_j - tau_s) - 2 zeta w tau_s' (0: an ideal sensor); the law reads
      tau_s and tau_s' for tau_j and tau_j';
    * ``current_loop_tc`` [s]: the current loop's lag T_c tau_m' = u - tau_m between the
      held command u and the motor torque of (4) (0: none).

    Noise, offset, quantisation and friction are not linear and stay out of the check.
    """

    measurement_delay: int = 0
    actuation_delay: int = 0
    sensor_fn: float = 0.0
    sensor_zeta: float = 0.7
    current_loop_tc: float = 0.0

    def __post_init__(self) -> None:
        for name in ("measurement_delay", "actuation_delay"):
            check_delay(getattr(self, name), f"bench.{name}")
        _nonneg("bench.sensor_fn", self.sensor_fn)
        _nonneg("bench.current_loop_tc", self.current_loop_tc)
        if _nonneg("bench.sensor_zeta", self.sensor_zeta) <= 0.0:
            raise ConfigError("bench.sensor_zeta", f"must be > 0, got {self.sensor_zeta!r}")

    @property
    def ideal(self) -> bool:
        return not (self.measurement_delay or self.actuation_delay or self.sensor_fn or self.current_loop_tc)


NO_BENCH = Bench()

Benches = Bench | Sequence[Bench]
"""One :class:`Bench` for every joint, or one per joint."""


def _bench_of(bench: Benches, j: int) -> Bench:
    if isinstance(bench, Bench):
        return bench
    if not 0 <= j < len(bench):
        raise ConfigError("bench", f"no bench effects given for joint {j} ({len(bench)} given)")
    return bench[j]


def _bench_plant(actuator: ActuatorParams, j: int, link: Link, bench: Bench
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_link_plant` with the bench's current-loop lag (state tau_m, driven by the
    held command) and torque-sensor dynamics (states tau_s, tau_s', read for tau_j and
    tau_j'): state [q, qdot, theta, thetadot; tau_m; tau_s, tau_s']."""
    A, b, S = _link_plant(actuator, j, link)
    lag, sensor = bench.current_loop_tc > 0.0, bench.sensor_fn > 0.0
    if not (lag or sensor):
        return A, b, S
    B, K, Dj = _joint(actuator, j)
    n = 4 + int(lag) + 2 * int(sensor)
    Aa, ba, Sa = np.zeros((n, n)), np.zeros(n), np.zeros((S.shape[0], n))
    Aa[:4, :4], Sa[:, :4] = A, S
    i = 4
    if lag:
        Tc = bench.current_loop_tc
        Aa[3, i] = 1.0 / B            # tau_m in (4)
        Aa[i, i], ba[i] = -1.0 / Tc, 1.0 / Tc
        i += 1
    else:
        ba[:4] = b
    if sensor:
        w, z = 2.0 * math.pi * bench.sensor_fn, bench.sensor_zeta
        Aa[i, i + 1] = 1.0
        Aa[i + 1, :4] = w * w * np.array([-K, -Dj, K, Dj])    # w^2 tau_j (5)
        Aa[i + 1, i], Aa[i + 1, i + 1] = -w * w, -2.0 * z * w
        Sa[5], Sa[6] = 0.0, 0.0
        Sa[5, i], Sa[6, i + 1] = 1.0, 1.0
    return Aa, ba, Sa


def _measurement_delay(Ad: np.ndarray, bd: np.ndarray, S: np.ndarray, d: int
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plant with a delay line of ``d`` past states, the signals read off the oldest:
    state [x_k; x_k-1; ...; x_k-d]."""
    if d == 0:
        return Ad, bd, S
    n = Ad.shape[0]
    N = n * (d + 1)
    Am = np.zeros((N, N))
    Am[:n, :n] = Ad
    for i in range(d):
        Am[n * (i + 1):n * (i + 2), n * i:n * (i + 1)] = np.eye(n)
    bm = np.zeros(N)
    bm[:n] = bd
    Sm = np.zeros((S.shape[0], N))
    Sm[:, n * d:] = S
    return Am, bm, Sm


#: rows of the exact signals (SIGNALS order) that the chain samples: q, theta, tau_j
RAW = (0, 3, 5)


def _alpha(fc: float | None, dt: float) -> float:
    """The low-pass's weight of :class:`~.signals.LowPass` (1: no filter)."""
    return 1.0 if fc is None else 1.0 - math.exp(-2.0 * math.pi * fc * dt)


def chain_maps(chain: SignalChainParams) -> tuple[np.ndarray, np.ndarray]:
    """(P, Q) of the signal chain of Fig. 11, linear (quantisation left out): the signals
    s_k (SIGNALS order) = P s_{k-1} + Q r_k, with r_k = [q, theta, tau_j] sampled at k.

    The chain's state is the last sample's signals: each filtered derivative
    y_k = (1 - a) y_{k-1} + (a / T) (x_k - x_{k-1}), a = 1 - exp(-2 pi fc T), with
    qdot_c from q, qddot_c from qdot_c, thetadot_c from theta, tau_j_dot_c from tau_j.
    """
    T = chain.dt
    a1, a2, a3, a4 = (_alpha(f, T) for f in (chain.fc_qdot, chain.fc_qddot, chain.fc_thetadot, chain.fc_tau_j_dot))
    P, Q = np.zeros((7, 7)), np.zeros((7, 3))
    Q[0, 0] = 1.0                                        # q
    P[1, 1], P[1, 0], Q[1, 0] = 1.0 - a1, -a1 / T, a1 / T  # qdot_c
    # qddot_c = (1 - a2) qddot_c,k-1 + (a2 / T) (qdot_c,k - qdot_c,k-1)
    P[2] = (a2 / T) * P[1]
    P[2, 2] += 1.0 - a2
    P[2, 1] -= a2 / T
    Q[2] = (a2 / T) * Q[1]
    Q[3, 1] = 1.0                                        # theta
    P[4, 4], P[4, 3], Q[4, 1] = 1.0 - a3, -a3 / T, a3 / T  # thetadot_c
    Q[5, 2] = 1.0                                        # tau_j
    P[6, 6], P[6, 5], Q[6, 2] = 1.0 - a4, -a4 / T, a4 / T  # tau_j_dot_c
    return P, Q


def _with_chain(Ad: np.ndarray, bd: np.ndarray, S: np.ndarray, chain: SignalChainParams
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plant with the chain's state appended, [x_k; s_k-1], the law reading the
    chain's signals s_k = P s_k-1 + Q R x_k (R: the sampled rows q, theta, tau_j of S)."""
    P, Q = chain_maps(chain)
    n = Ad.shape[0]
    QR = Q @ S[list(RAW)]
    A = np.zeros((n + 7, n + 7))
    A[:n, :n] = Ad
    A[n:, :n], A[n:, n:] = QR, P                          # the next chain state is s_k
    b = np.concatenate([bd, np.zeros(7)])
    return A, b, np.hstack([QR, P])


def _check_chain(chain: SignalChainParams | None, rate_hz: float) -> SignalChainParams | None:
    if chain is not None and not math.isclose(float(chain.rate_hz), float(rate_hz), rel_tol=1e-12):
        raise ConfigError("signal.rate_hz", f"the chain runs at {chain.rate_hz:g} Hz, the check at {rate_hz:g} Hz")
    return chain


def _closed_matrix(law: LawMaps, actuator: ActuatorParams, j: int, dt: float, delay: int, link: Link,
                   bench: Bench = NO_BENCH, chain: SignalChainParams | None = None) -> np.ndarray:
    A, b, S = _bench_plant(actuator, j, link, bench)
    Ad, bd = _zoh(A, b, dt)
    Ad, bd, S = _measurement_delay(Ad, bd, S, bench.measurement_delay)
    if chain is not None:
        Ad, bd, S = _with_chain(Ad, bd, S, chain)
    return _loop_matrix(Ad, bd, S, law, delay + bench.actuation_delay)


def closed_loop_matrix(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
                       rate_hz: float, delay: int, link: Link, j: int = 0, bench: Bench = NO_BENCH,
                       chain: SignalChainParams | None = None) -> np.ndarray:
    """One-period map of joint ``j`` with the link and its environment.

    State [q, qdot, theta, thetadot; the bench's tau_m and tau_s, tau_s' where it has them;
    the ``measurement_delay`` past plant states; with a ``chain``, its last signals (SIGNALS
    order); controller states; the ``delay`` + ``actuation_delay`` commands not yet applied].
    """
    dt = 1.0 / check_rate(rate_hz)
    return _closed_matrix(law_maps(actuator, impedance, torque, dt)[j], actuator, j, dt, check_delay(delay), link,
                          bench, _check_chain(chain, rate_hz))


@dataclass(frozen=True)
class ClosedLoopReport:
    """(a): per joint spectral radius of the one-period map with the link on K_e, D_e."""

    rate_hz: float
    delay_cycles: int
    link: Link
    stable: bool
    spectral_radius: list[float]


def closed_loop(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
                rate_hz: float, delay: int, link: Link, bench: Benches = NO_BENCH,
                chain: SignalChainParams | None = None) -> ClosedLoopReport:
    """(a) Stability of the sampled loop on the link's environment (all joints), with the
    bench's linear effects and, given a ``chain``, the signals of Fig. 11."""
    dt = 1.0 / check_rate(rate_hz)
    delay, chain = check_delay(delay), _check_chain(chain, rate_hz)
    laws = law_maps(actuator, impedance, torque, dt)
    rho = [spectral_radius(_closed_matrix(laws[j], actuator, j, dt, delay, link, _bench_of(bench, j), chain))
           for j in range(actuator.n)]
    return ClosedLoopReport(float(rate_hz), delay, link, bool(max(rho) < 1.0), rho)


@dataclass(frozen=True)
class RobustReport:
    """Stability against every spring 0 <= K_e <= K_e_max and damper 0 <= D_e <= D_e_max
    (on a grid: 0 and 40 log-spaced springs, 0 and 4 log-spaced dampers).

    ``spectral_radius``: the largest over the grid (< 1: stable for all);
    ``decay_rate`` = -rate ln(spectral_radius) [1/s], the slowest decay as a
    continuous-time rate (< 0: the growth rate); ``worst``: the (K_e, D_e) where it occurs,
    ``worst_joint`` the joint (of ``joints``) and ``worst_inertia`` its link inertia."""

    rate_hz: float
    delay_cycles: int
    K_e_max: float
    D_e_max: float
    stable: bool
    spectral_radius: float
    worst: tuple[float, float]
    bench: Bench = NO_BENCH
    chain: SignalChainParams | None = None
    worst_joint: int = 0
    joints: int = 1
    worst_inertia: float = 1.0

    @property
    def decay_rate(self) -> float:
        return -self.rate_hz * math.log(self.spectral_radius) if self.spectral_radius > 0 else math.inf

    def reason(self) -> str:
        """One line naming rate, delay, the bench's effects, the chain and margin."""
        head = (f"sampled loop at {self.rate_hz:g} Hz with {self.delay_cycles} cycle(s) of delay"
                f"{_effects_text(self.bench, self.chain)}, "
                f"against springs up to {self.K_e_max:g} N m/rad and dampers up to {self.D_e_max:g} N m s/rad")
        K_e, D_e = self.worst
        state = "stable" if self.stable else "UNSTABLE"
        where = (f" on joint {self.worst_joint} (link inertia {self.worst_inertia:.4g} kg m^2)"
                 if self.joints > 1 else "")
        return (f"{head}: {state}, spectral radius {self.spectral_radius:.6f} (decay rate "
                f"{self.decay_rate:+.4g} 1/s) at K_e = {K_e:g}, D_e = {D_e:g}{where}")


def _effects_text(b: Bench, chain: SignalChainParams | None) -> str:
    """' (signals 2 cycle(s) old, a 200 Hz torque sensor, ...)', or '' for none."""
    parts = ([f"signals {b.measurement_delay} cycle(s) old"] if b.measurement_delay else []) + \
            ([f"a {b.sensor_fn:g} Hz torque sensor"] if b.sensor_fn else []) + \
            ([f"a {1e3 * b.current_loop_tc:g} ms current-loop lag"] if b.current_loop_tc else [])
    if chain is not None:
        parts.append(_chain_text(chain))
    return f" ({', '.join(parts)})" if parts else ""


def _chain_text(chain: SignalChainParams) -> str:
    fc = [f"{k} {v:g} Hz" for k, v in (("qdot", chain.fc_qdot), ("qddot", chain.fc_qddot),
                                       ("thetadot", chain.fc_thetadot), ("tau_j_dot", chain.fc_tau_j_dot))
          if v is not None]
    return (f"the signals of Fig. 11, low-passed at {', '.join(fc)}" if fc else
            "the signals of Fig. 11, plain backward differences")


def environment_grid(K_e_max: float, D_e_max: float) -> tuple[np.ndarray, np.ndarray]:
    """The springs and dampers :func:`robust_check` tries."""
    K = np.concatenate([[0.0], np.logspace(0.0, math.log10(K_e_max), 40)]) if K_e_max >= 1.0 else \
        np.array([0.0, K_e_max])
    D = np.concatenate([[0.0], np.logspace(-1.0, math.log10(D_e_max), 4)]) if D_e_max > 0.1 else \
        np.array(sorted({0.0, D_e_max}))
    return np.unique(K), np.unique(D)


def robust_check(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains, rate_hz: float,
                 delay: int, K_e_max: float, D_e_max: float = 0.0, link: Link | None = None,
                 bench: Benches = NO_BENCH, chain: SignalChainParams | None = None) -> RobustReport:
    """Stability of the sampled loop against all springs and dampers up to a bound
    (``link`` gives M, D_l and D_m; its K_e, D_e are ignored), with the bench's linear
    effects and, given a ``chain``, the signals of Fig. 11."""
    dt = 1.0 / check_rate(rate_hz)
    delay, chain = check_delay(delay), _check_chain(chain, rate_hz)
    K_e_max, D_e_max = _nonneg("K_e_max", K_e_max), _nonneg("D_e_max", D_e_max)
    base = link or Link()
    laws = law_maps(actuator, impedance, torque, dt)
    Ks, Ds = environment_grid(K_e_max, D_e_max)
    worst, rho_max, worst_j = (0.0, 0.0), -math.inf, 0
    for K_e in Ks:
        for D_e in Ds:
            env = Link(base.M, base.D_l, float(K_e), float(D_e), base.D_m)
            for j in range(actuator.n):
                r = spectral_radius(_closed_matrix(laws[j], actuator, j, dt, delay, env, _bench_of(bench, j), chain))
                if r > rho_max:
                    rho_max, worst, worst_j = r, (float(K_e), float(D_e)), j
    extra = max(_bench_of(bench, j).actuation_delay for j in range(actuator.n))
    return RobustReport(float(rate_hz), delay + extra, K_e_max, D_e_max, bool(rho_max < 1.0), rho_max, worst,
                        _bench_of(bench, 0) if actuator.n else NO_BENCH, chain, worst_j, actuator.n,
                        base.inertia(worst_j))


@dataclass(frozen=True)
class PortReport:
    """(b): the sampled port's verdict.

    ``margin``: min over 0 < w < w_s/2 of Re G(jw) / K_d -- the port's worst damping
    relative to the damping (6) promises (Re G -> K_d as w -> 0 in the ideal loop);
    >= 0 is passive on the grid.  ``min_re`` [N m s/rad] is that minimum itself: when
    negative, ``-min_re`` is the link-side viscous damping that would make the port
    passive.  ``pr_index``: min Re G/|G| (cosine of the worst phase, as
    ``exact_check``).  ``worst_hz``: where ``margin`` occurs.  ``torque_loop_radius``:
    spectral radius with the link clamped (< 1: a steady state exists).  Lists per joint.
    """

    rate_hz: float
    delay_cycles: int
    passive: bool
    margin: float
    min_re: float
    torque_loop_radius: list[float]
    margins: list[float]
    pr_index: list[float]
    worst_hz: list[float]
    bench: Bench = NO_BENCH
    chain: SignalChainParams | None = None

    @property
    def damping_needed(self) -> float:
        """Link-side viscous damping [N m s/rad] that would make the port passive."""
        return max(0.0, -self.min_re)

    def reason(self) -> str:
        """One line naming rate, delay, the bench's effects, the chain and margin."""
        head = (f"sampled loop at {self.rate_hz:g} Hz with {self.delay_cycles} cycle(s) of delay"
                f"{_effects_text(self.bench, self.chain)}")
        if max(self.torque_loop_radius, default=0.0) >= 1.0:
            return f"{head}: torque loop unstable (spectral radius {max(self.torque_loop_radius):.6f})"
        j = int(np.argmin(self.margins)) if self.margins else 0
        state = "passive" if self.passive else "NOT passive"
        extra = "" if self.passive else f", {self.damping_needed:.4g} N m s/rad of link damping short"
        return f"{head}: port {state}, margin {self.margin:+.4f} at {self.worst_hz[j]:.4g} Hz{extra}"


def _clamped_plant(actuator: ActuatorParams, j: int, D_m: float, bench: Bench
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, S) of joint ``j``'s motor side with the link clamped (q = qdot = 0): state
    [theta, thetadot; the bench's tau_m; tau_s, tau_s'], S the sampled signals (SIGNALS rows)."""
    A, b, S = _bench_plant(actuator, j, Link(M=1.0, D_m=D_m), bench)
    A, b, S = A[2:, 2:], b[2:], S[:, 2:].copy()
    S[2] = 0.0                          # qddot: the link does not move
    return A, b, S


def _signal_map(chain: SignalChainParams | None, z: complex, md: int) -> np.ndarray:
    """The signals the law reads per unit of the exact signals at z = e^{jwT} (SIGNALS
    order): the measurement delay z^-md, then the chain (I - z^-1 P)^-1 Q on q, theta, tau_j."""
    zd = z ** (-md)
    if chain is None:
        return zd * np.eye(len(SIGNALS))
    P, Q = chain_maps(chain)
    R = np.zeros((3, len(SIGNALS)))
    R[[0, 1, 2], list(RAW)] = 1.0
    return zd * np.linalg.solve(np.eye(len(SIGNALS)) - P / z, Q @ R)


def port_response(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
                  rate_hz: float, delay: int, omega: np.ndarray, j: int = 0, D_m: float = 0.0,
                  bench: Bench = NO_BENCH, chain: SignalChainParams | None = None) -> np.ndarray:
    """G(jw) = tau_j(w) / (-qdot(w)) of the sampled loop (fundamental component), 0 < w < pi rate.

    For q = e^{jwt}: the signals at the samples are known up to the motor's response to
    the held command; the command solves one scalar equation per frequency; tau_j's
    component at w is the motor-spring response to q plus that to the held staircase,
    whose component at w is U (1 - e^{-jwT}) / (jwT).  With the bench: the sensor's
    H_s(jw) on the torque the law reads, the lag 1 / (1 + jw T_c) on the staircase, the
    delays as powers of z; with a ``chain``, the signals of Fig. 11.
    """
    rate_hz, delay, D_m = check_rate(rate_hz), check_delay(delay), _nonneg("D_m", D_m)
    chain = _check_chain(chain, rate_hz)
    dt = 1.0 / rate_hz
    w = np.asarray(omega, dtype=float)
    if np.any(w <= 0.0) or np.any(w >= math.pi * rate_hz):
        raise ConfigError("omega", "frequencies must lie in (0, pi * rate)")
    law = law_maps(actuator, impedance, torque, dt)[j]
    B, K, Dj = _joint(actuator, j)
    Am, bm, Su = _clamped_plant(actuator, j, D_m, bench)
    Ad, bd = _zoh(Am, bm, dt)
    s = 1j * w
    z = np.exp(s * dt)
    den = B * s**2 + (Dj + D_m) * s + K
    th_q = (K + Dj * s) / den          # theta / q with tau_m = 0
    th_u = 1.0 / den                   # theta / tau_m (continuous)
    if bench.current_loop_tc > 0.0:
        th_u = th_u / (1.0 + s * bench.current_loop_tc)
    tj_q = (K + Dj * s) * (th_q - 1.0)
    # the exact signals at the samples per unit q, from the motion itself ...
    if bench.sensor_fn > 0.0:
        wn, zeta = 2.0 * math.pi * bench.sensor_fn, bench.sensor_zeta
        ts_q = wn * wn / (s**2 + 2.0 * zeta * wn * s + wn * wn) * tj_q
        sq = np.stack([np.ones_like(s), s, s**2, th_q, s * th_q, ts_q, s * ts_q])
    else:
        sq = np.stack([np.ones_like(s), s, s**2, th_q, s * th_q, tj_q, K * s * (th_q - 1.0)])
    # ... and per unit of applied command (the motor's response to the staircase, at the samples)
    nx, n_m = law.F.shape[0], Ad.shape[0]
    d = delay + bench.actuation_delay
    tau = np.empty_like(s)
    for i, zi in enumerate(z):
        m = np.linalg.solve(zi * np.eye(n_m) - Ad, bd)
        Cz = law.C @ np.linalg.solve(zi * np.eye(nx) - law.F, law.G) + law.D if nx else law.D
        Cz = Cz @ _signal_map(chain, zi, bench.measurement_delay)
        zd = zi ** (-d)
        tau[i] = (Cz @ sq[:, i]) / (1.0 - (Cz @ (Su @ m)) * zd)    # tau = Cz (sq + Su m z^-d tau)
    U = tau * z ** (-d)
    hold = (1.0 - np.exp(-s * dt)) / (s * dt)
    theta = th_q + th_u * U * hold
    tau_j = (K + Dj * s) * (theta - 1.0)
    return tau_j / (-s)


def torque_loop_radius(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
                       rate_hz: float, delay: int, j: int = 0, D_m: float = 0.0, bench: Bench = NO_BENCH,
                       chain: SignalChainParams | None = None) -> float:
    """Spectral radius of the sampled torque loop with the link clamped (q = 0)."""
    rate_hz, delay = check_rate(rate_hz), check_delay(delay)
    chain = _check_chain(chain, rate_hz)
    dt = 1.0 / rate_hz
    law = law_maps(actuator, impedance, torque, dt)[j]
    A, b, S = _clamped_plant(actuator, j, D_m, bench)
    Ad, bd = _zoh(A, b, dt)
    Ad, bd, S = _measurement_delay(Ad, bd, S, bench.measurement_delay)
    if chain is not None:
        Ad, bd, S = _with_chain(Ad, bd, S, chain)
    return spectral_radius(_loop_matrix(Ad, bd, S, law, delay + bench.actuation_delay))


def nyquist_grid(rate_hz: float, n: int = N_GRID) -> np.ndarray:
    """Frequencies [rad/s] from 1e-3 rad/s to just below the Nyquist frequency."""
    return np.logspace(-3.0, math.log10(math.pi * rate_hz * (1.0 - 1e-6)), n)


def port_check(actuator: ActuatorParams, impedance: ImpedanceGains, torque: TorqueGains,
               rate_hz: float, delay: int, D_m: float = 0.0, omega: np.ndarray | None = None,
               bench: Benches = NO_BENCH, chain: SignalChainParams | None = None) -> PortReport:
    """(b) Passivity verdict of the sampled port (see the module docstring), with the
    bench's linear effects and, given a ``chain``, the signals of Fig. 11."""
    rate_hz, delay = check_rate(rate_hz), check_delay(delay)
    w = nyquist_grid(rate_hz) if omega is None else np.asarray(omega, dtype=float)
    radii, margins, pr, worst, re_min = [], [], [], [], math.inf
    for j in range(actuator.n):
        bj = _bench_of(bench, j)
        radii.append(torque_loop_radius(actuator, impedance, torque, rate_hz, delay, j, D_m, bj, chain))
        G = port_response(actuator, impedance, torque, rate_hz, delay, w, j, D_m, bj, chain)
        i = int(np.argmin(G.real))
        margins.append(float(G.real[i] / float(impedance.K_d[j])) if impedance.K_d[j] > 0 else
                       (math.inf if G.real[i] >= 0 else -math.inf))
        pr.append(float(np.min(G.real / np.abs(G))))
        worst.append(float(w[i] / (2.0 * math.pi)))
        re_min = min(re_min, float(G.real[i]))
    extra = max((_bench_of(bench, j).actuation_delay for j in range(actuator.n)), default=0)
    b0 = _bench_of(bench, 0) if actuator.n else NO_BENCH
    if max(radii, default=0.0) >= 1.0:
        return PortReport(rate_hz, delay + extra, False, -math.inf, -math.inf, radii, margins, pr, worst, b0, chain)
    m = min(margins, default=math.inf)
    return PortReport(rate_hz, delay + extra, bool(m >= 0.0), m, re_min, radii, margins, pr, worst, b0, chain)
