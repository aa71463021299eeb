"""Typed, validated parameter sets of the control core, vectorised over N joints.

Every quantity is a float array of shape ``(N,)`` (diagonal matrices of the paper,
footnote 3).  Construction validates each field and raises :class:`ConfigError`
naming the offending parameter; there is no silent fallback.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from dataclasses import dataclass, field, fields
from typing import Any, Iterable, Literal, Mapping

import numpy as np

ArrayLike = float | int | Iterable[float] | np.ndarray

TORQUE_LAWS = ("sea_tc_df", "svea_tc_df", "svea_tc_vs", "sea_tc_vs")
TorqueLaw = Literal["sea_tc_df", "svea_tc_df", "svea_tc_vs", "sea_tc_vs"]


class ConfigError(ValueError):
    """A parameter is missing, malformed or outside its valid range.

    :param name: dotted name of the parameter, e.g. ``actuator.K_j``.
    :param message: what is wrong with it.
    """

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"{name}: {message}")
        self.name = name
        self.message = message


def as_joint_array(name: str, value: ArrayLike, n: int | None = None) -> np.ndarray:
    """Convert ``value`` to a finite float array of shape ``(n,)``.

    A scalar is broadcast to ``n`` joints.  NaN/inf, non-numbers and a wrong
    length raise :class:`ConfigError` naming ``name``.
    """
    if isinstance(value, (bool, str, bytes)) or (isinstance(value, (list, tuple)) and
                                                 any(isinstance(v, (bool, str, bytes)) for v in value)):
        raise ConfigError(name, f"expected a number or list of numbers, got {value!r}")
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ConfigError(name, f"expected a number or list of numbers, got {value!r}") from None
    if arr.ndim != 1:
        raise ConfigError(name, f"expected a scalar or a flat list, got shape {arr.shape}")
    if n is not None:
        if arr.size == 1 and n != 1:
            arr = np.full(n, arr[0])
        elif arr.size != n:
            raise ConfigError(name, f"expected {n} values (one per joint), got {arr.size}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = int(np.flatnonzero(bad)[0])
        raise ConfigError(f"{name}[{idx}]", f"must be finite, got {float(arr[idx])!r}")
    return arr.copy()


def as_gain(value: np.ndarray) -> np.ndarray | float:
    """A per-joint vector as a control law evaluates it: a float for one joint, so that
    the law takes and returns floats (the scalar chain) as well as arrays; else the
    array itself."""
    return float(value[0]) if value.size == 1 else value


def law_view(obj: Any, names: Iterable[str]) -> SimpleNamespace:
    """The per-joint fields ``names`` of a parameter object through :func:`as_gain`."""
    return SimpleNamespace(**{k: as_gain(getattr(obj, k)) for k in names})


def check_range(
    name: str,
    arr: np.ndarray,
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
) -> None:
    """Raise :class:`ConfigError` if any element of ``arr`` violates the bounds."""
    for i, v in enumerate(arr):
        if gt is not None and not v > gt:
            raise ConfigError(f"{name}[{i}]", f"must be > {gt:g}, got {v:g}")
        if ge is not None and not v >= ge:
            raise ConfigError(f"{name}[{i}]", f"must be >= {ge:g}, got {v:g}")
        if le is not None and not v <= le:
            raise ConfigError(f"{name}[{i}]", f"must be <= {le:g}, got {v:g}")


def _check_scalar(name: str, value: Any, *, gt: float | None = None, ge: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(name, f"expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(name, f"must be finite, got {v!r}")
    if gt is not None and not v > gt:
        raise ConfigError(name, f"must be > {gt:g}, got {v:g}")
    if ge is not None and not v >= ge:
        raise ConfigError(name, f"must be >= {ge:g}, got {v:g}")
    return v


@dataclass(frozen=True)
class ActuatorParams:
    """Motor/joint parameters of (4)-(5): motor inertia B, joint stiffness K_j and
    viscosity D_j (an SEA when D_j = 0), and the motor torque limit.

    Units are link-side (gear ratio reflected, Table II footnote 6).
    """

    B: np.ndarray
    K_j: np.ndarray
    D_j: np.ndarray
    tau_m_max: np.ndarray

    @classmethod
    def create(
        cls,
        B: ArrayLike,
        K_j: ArrayLike,
        D_j: ArrayLike = 0.0,
        tau_m_max: ArrayLike = math.inf,
        n: int | None = None,
        prefix: str = "actuator",
    ) -> "ActuatorParams":
        """Validate and broadcast the fields to ``n`` joints."""
        if n is None:
            n = max(np.size(v) for v in (B, K_j, D_j))
        B_ = as_joint_array(f"{prefix}.B", B, n)
        K_ = as_joint_array(f"{prefix}.K_j", K_j, n)
        D_ = as_joint_array(f"{prefix}.D_j", D_j, n)
        try:
            if isinstance(tau_m_max, bool) or any(isinstance(v, bool) for v in np.atleast_1d(tau_m_max).tolist()):
                raise TypeError
            tmax = np.atleast_1d(np.asarray(tau_m_max, dtype=float))
        except (TypeError, ValueError):
            raise ConfigError(f"{prefix}.tau_m_max", f"expected a number (inf: no limit), got {tau_m_max!r}") from None
        if tmax.size == 1:
            tmax = np.full(n, tmax[0])
        if tmax.ndim != 1 or tmax.size != n or np.isnan(tmax).any():
            raise ConfigError(f"{prefix}.tau_m_max", f"expected {n} non-NaN values, got {tau_m_max!r}")
        check_range(f"{prefix}.B", B_, gt=0.0)
        check_range(f"{prefix}.K_j", K_, gt=0.0)
        check_range(f"{prefix}.D_j", D_, ge=0.0)
        check_range(f"{prefix}.tau_m_max", tmax, gt=0.0)
        return cls(B_, K_, D_, tmax)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.B.size)

    @property
    def is_sea(self) -> bool:
        """True when every joint is a pure SEA (D_j = 0)."""
        return bool(np.all(self.D_j == 0.0))


@dataclass(frozen=True)
class ImpedanceGains:
    """Diagonal PD gains K_p, K_d of the impedance law (6)."""

    K_p: np.ndarray
    K_d: np.ndarray

    @classmethod
    def create(cls, K_p: ArrayLike, K_d: ArrayLike, n: int | None = None,
               prefix: str = "impedance") -> "ImpedanceGains":
        """Validate (K_p > 0, K_d > 0, as Theorem 1 needs) and broadcast."""
        if n is None:
            n = max(np.size(K_p), np.size(K_d))
        kp = as_joint_array(f"{prefix}.K_p", K_p, n)
        kd = as_joint_array(f"{prefix}.K_d", K_d, n)
        check_range(f"{prefix}.K_p", kp, gt=0.0)
        check_range(f"{prefix}.K_d", kd, gt=0.0)
        return cls(kp, kd)

    @property
    def n(self) -> int:
        return int(self.K_p.size)


@dataclass(frozen=True)
class TorqueGains:
    """Gains of one inner torque loop.

    * ``sea_tc_df``: L_d, L_p, L_i of the PID (12) (L_i = 0 gives the PD of Remark 2).
    * ``svea_tc_df``: L_p, L_i of the PI (18); L_d must be 0.
    * ``svea_tc_vs``: L_p of (44) and the motor velocity servo P_w, I_w of (43).
    * ``sea_tc_vs``: torque PI L_p, L_i of (38) feeding the velocity PI P_w, I_w of (37).

    ``load_comp`` in [0, 1] scales the B*qddot cancellation (Sec. IV-C: never
    over-compensate); ``gravity_ff`` enables the tau_g double-derivative terms.
    ``sigma`` records the tuning parameter when the gains came from (46)/(47).
    """

    law: TorqueLaw
    L_d: np.ndarray
    L_p: np.ndarray
    L_i: np.ndarray
    P_w: np.ndarray
    I_w: np.ndarray
    load_comp: float = 1.0
    gravity_ff: bool = True
    sigma: np.ndarray | None = None

    @classmethod
    def create(
        cls,
        law: str,
        *,
        L_d: ArrayLike = 0.0,
        L_p: ArrayLike = 0.0,
        L_i: ArrayLike = 0.0,
        P_w: ArrayLike = 0.0,
        I_w: ArrayLike = 0.0,
        load_comp: float = 1.0,
        gravity_ff: bool = True,
        sigma: ArrayLike | None = None,
        n: int | None = None,
        prefix: str = "torque",
    ) -> "TorqueGains":
        """Validate the gains the chosen law uses; reject the ones it cannot use."""
        if law not in TORQUE_LAWS:
            raise ConfigError(f"{prefix}.law", f"unknown law {law!r}; expected one of {', '.join(TORQUE_LAWS)}")
        if n is None:
            n = max(np.size(v) for v in (L_d, L_p, L_i, P_w, I_w))
        arrs = {k: as_joint_array(f"{prefix}.{k}", v, n)
                for k, v in dict(L_d=L_d, L_p=L_p, L_i=L_i, P_w=P_w, I_w=I_w).items()}
        for k, a in arrs.items():
            check_range(f"{prefix}.{k}", a, ge=0.0)
        need_pos = {
            "sea_tc_df": ("L_d", "L_p"),
            "svea_tc_df": ("L_p",),
            "svea_tc_vs": ("L_p", "P_w"),
            "sea_tc_vs": ("L_p", "P_w"),
        }[law]
        for k in need_pos:
            check_range(f"{prefix}.{k}", arrs[k], gt=0.0)
        unused = {
            "sea_tc_df": ("P_w", "I_w"),
            "svea_tc_df": ("L_d", "P_w", "I_w"),
            "svea_tc_vs": ("L_d", "L_i"),
            "sea_tc_vs": ("L_d",),
        }[law]
        for k in unused:
            if np.any(arrs[k] != 0.0):
                raise ConfigError(f"{prefix}.{k}", f"is not used by {law} and must be 0, got {arrs[k].tolist()}")
        lc = _check_scalar(f"{prefix}.load_comp", load_comp, ge=0.0)
        if lc > 1.0:
            raise ConfigError(f"{prefix}.load_comp",
                              f"must be in [0, 1] (never over-compensate B*qddot, Sec. IV-C), got {lc:g}")
        if not isinstance(gravity_ff, bool):
            raise ConfigError(f"{prefix}.gravity_ff", f"expected true/false, got {gravity_ff!r}")
        sig = None
        if sigma is not None:
            sig = as_joint_array(f"{prefix}.sigma", sigma, n)
            check_range(f"{prefix}.sigma", sig, gt=0.0)
        return cls(law, arrs["L_d"], arrs["L_p"], arrs["L_i"], arrs["P_w"], arrs["I_w"], lc, gravity_ff, sig)

    @property
    def n(self) -> int:
        return int(self.L_p.size)

    def as_dict(self) -> dict[str, Any]:
        """Plain-python view (lists), e.g. for JSON."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


CUTOFFS = ("fc_qdot", "fc_qddot", "fc_thetadot", "fc_tau_j_dot")
"""The low-pass cut-offs of the signal chain of Fig. 11 (:class:`SignalChainParams`)."""


@dataclass(frozen=True)
class SignalChainParams:
    """The discrete signal chain of Fig. 11.

    ``rate_hz`` control rate; ``encoder_resolution`` quantisation step [rad] of the
    link and motor encoders (0: none); ``tau_j_resolution`` of the torque sensor
    [Nm] (0: none); first-order low-pass cut-offs [Hz] (``None``: no filter) for the
    differentiated signals; ``delay_samples`` computation delay (0 or 1).
    """

    rate_hz: float = 3000.0
    encoder_resolution: float = 0.0
    tau_j_resolution: float = 0.0
    fc_qdot: float | None = None
    fc_qddot: float | None = None
    fc_thetadot: float | None = None
    fc_tau_j_dot: float | None = None
    delay_samples: int = 0

    def __post_init__(self) -> None:
        _check_scalar("signal.rate_hz", self.rate_hz, gt=0.0)
        _check_scalar("signal.encoder_resolution", self.encoder_resolution, ge=0.0)
        _check_scalar("signal.tau_j_resolution", self.tau_j_resolution, ge=0.0)
        nyquist = 0.5 * float(self.rate_hz)
        for name in CUTOFFS:
            v = getattr(self, name)
            if v is not None:
                _check_scalar(f"signal.{name}", v, gt=0.0)
                if v >= nyquist:
                    raise ConfigError(f"signal.{name}",
                                      f"cut-off {v:g} Hz must be below the Nyquist frequency {nyquist:g} Hz")
        if (isinstance(self.delay_samples, bool) or not isinstance(self.delay_samples, (int, np.integer))
                or self.delay_samples not in (0, 1)):
            raise ConfigError("signal.delay_samples", f"must be 0 or 1, got {self.delay_samples!r}")

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / float(self.rate_hz)


@dataclass(frozen=True)
class GravityParams:
    """Gravity model selection: ``none``, a per-joint pendulum m*g*l*sin(q), or ``urdf``:
    tau_g(q) of the coupled links from the robot description's inertias, with gravity
    ``g`` along the description's -z (``description`` and ``joint_names`` come from the
    system file's ``robot_description``)."""

    model: Literal["none", "pendulum", "urdf"] = "none"
    m: np.ndarray = field(default_factory=lambda: np.zeros(1))
    l: np.ndarray = field(default_factory=lambda: np.zeros(1))
    g: float = 9.81
    description: Path | None = None
    joint_names: tuple[str, ...] = ()

    @classmethod
    def create(cls, model: str = "none", m: ArrayLike = 0.0, l: ArrayLike = 0.0,
               g: float = 9.81, n: int = 1, prefix: str = "gravity", description: Path | None = None,
               joint_names: tuple[str, ...] = ()) -> "GravityParams":
        if model not in ("none", "pendulum", "urdf"):
            raise ConfigError(f"{prefix}.model", f"unknown gravity model {model!r}; expected 'none', 'pendulum' "
                                                 f"or 'urdf'")
        m_ = as_joint_array(f"{prefix}.m", m, n)
        l_ = as_joint_array(f"{prefix}.l", l, n)
        g_ = _check_scalar(f"{prefix}.g", g, ge=0.0)
        if model == "pendulum":
            check_range(f"{prefix}.m", m_, ge=0.0)
            check_range(f"{prefix}.l", l_, ge=0.0)
        if model == "urdf":
            if description is None:
                raise ConfigError(f"{prefix}.model", "urdf takes the links' inertias from the robot description: "
                                                     "the system file needs robot_description")
            if np.any(m_ != 0.0) or np.any(l_ != 0.0):
                raise ConfigError(f"{prefix}.m", "urdf takes masses and lengths from the robot description; "
                                                 "give only g")
        return cls(model, m_, l_, g_, description, tuple(joint_names))  # type: ignore[arg-type]


def require_keys(name: str, mapping: Mapping[str, Any], allowed: Iterable[str]) -> None:
    """Reject unknown keys in a config section (typos must not be ignored)."""
    allowed = set(allowed)
    for k in mapping:
        if k not in allowed:
            raise ConfigError(f"{name}.{k}", f"unknown parameter; expected one of {', '.join(sorted(allowed))}")
