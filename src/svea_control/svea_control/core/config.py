"""Loading the YAML files in ``config/`` into the typed parameter sets.

A *system* file describes the hardware (``actuator``, ``gravity``, the joint names,
and the ``plant`` and optional ``bench`` sections that only the simulator reads); a
*controller* file the gains
(``impedance``, ``torque``) and the ``signal`` chain.  Unknown keys, missing
keys, NaN and out-of-range values raise :class:`ConfigError` naming the key.

Joint names (what ``joint_states`` and the other JointState topics carry) come from
``joint_names:`` (a list, one per joint), or from ``robot_description:`` (a URDF path,
relative to the system file, or a name under ``config/robots/``: its movable joints in
document order), or both if they agree; by default ``joint1 .. jointN``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from .params import (ActuatorParams, ConfigError, GravityParams, ImpedanceGains, SignalChainParams,
                     TorqueGains, require_keys)
from .paths import config_dir
from .robot_description import load_urdf, resolve_description
from .signals import ARCSEC
from .tuning import gains_from_sigma


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read one YAML mapping; a missing file or a non-mapping is a ConfigError."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(p), f"cannot read config file: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(str(p), f"not UTF-8 text (byte 0x{exc.object[exc.start]:02X} at offset {exc.start})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(str(p), f"invalid YAML{where}: {what}") from None
    if not isinstance(data, dict):
        raise ConfigError(str(p), "expected a mapping at the top level")
    return data


def _section(d: Mapping[str, Any], key: str, required: bool = True) -> Mapping[str, Any]:
    if key not in d:
        if required:
            raise ConfigError(key, "missing section")
        return {}
    v = d[key]
    if not isinstance(v, Mapping):
        raise ConfigError(key, f"expected a mapping, got {type(v).__name__}")
    return v


def _n_joints(d: Mapping[str, Any]) -> int:
    n = d.get("joints", 1)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError("joints", f"expected a positive integer, got {n!r}")
    return n


def default_joint_names(n: int) -> tuple[str, ...]:
    """``joint1 .. jointN`` (the same as ``svea_msgs_py.topics.joint_names(n)``)."""
    return tuple(f"joint{i + 1}" for i in range(n))


@dataclass(frozen=True)
class SystemConfig:
    """The hardware description: actuator, gravity, the joint names, the raw plant
    section, and the robot description file the names came from (None: none given)."""

    n: int
    actuator: ActuatorParams
    gravity: GravityParams
    plant: Mapping[str, Any]
    joint_names: tuple[str, ...] = ()
    robot_description: Path | None = None
    bench: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.joint_names:
            object.__setattr__(self, "joint_names", default_joint_names(self.n))
        elif len(self.joint_names) != self.n:
            raise ConfigError("joint_names", f"{len(self.joint_names)} names for {self.n} joints")


@dataclass(frozen=True)
class ControllerConfig:
    """Gains of both loops and the signal chain."""

    impedance: ImpedanceGains
    torque: TorqueGains
    signal: SignalChainParams


def _names_list(d: Mapping[str, Any], n: int) -> tuple[str, ...] | None:
    if "joint_names" not in d:
        return None
    raw = d["joint_names"]
    if not isinstance(raw, (list, tuple)):
        raise ConfigError("joint_names", f"expected a list of {n} names, got {raw!r}")
    for i, v in enumerate(raw):
        if not isinstance(v, str) or not v.strip():
            raise ConfigError(f"joint_names[{i}]", f"expected a non-empty name, got {v!r}")
        if v != v.strip():
            raise ConfigError(f"joint_names[{i}]", f"leading or trailing white space in {v!r}")
    names = tuple(raw)
    _check_names("joint_names", names, n)
    return names


def _check_names(key: str, names: tuple[str, ...], n: int) -> None:
    if len(names) != n:
        raise ConfigError(key, f"{len(names)} joint names {list(names)} for joints: {n}")
    for i, v in enumerate(names):
        if names.index(v) != i:
            raise ConfigError(f"{key}[{i}]", f"duplicate joint name {v!r}")


def _names_from_description(d: Mapping[str, Any], n: int, base_dir: Path | None) -> tuple[tuple[str, ...], Path] | None:
    if "robot_description" not in d:
        return None
    raw = d["robot_description"]
    if not isinstance(raw, str) or not raw.strip():
        raise ConfigError("robot_description", f"expected a URDF path or name, got {raw!r}")
    try:
        path = resolve_description(raw, base_dir)
        names = load_urdf(path).joint_names
    except ConfigError as exc:
        raise ConfigError("robot_description", f"{exc.name}: {exc.message}") from None
    if not names:
        raise ConfigError("robot_description", f"{path.name} has no movable joint")
    _check_names(f"robot_description ({path.name})", names, n)
    return names, path


def system_from_dict(d: Mapping[str, Any], base_dir: str | Path | None = None) -> SystemConfig:
    """Validate a system mapping (see module docstring); a relative ``robot_description``
    path is looked up in ``base_dir`` (the system file's directory) first."""
    require_keys("", d, ("joints", "actuator", "gravity", "plant", "description", "joint_names",
                         "robot_description", "bench"))
    n = _n_joints(d)
    # the names first: a wrong count there names `joints`, before every per-joint array would
    listed = _names_list(d, n)
    described = _names_from_description(d, n, None if base_dir is None else Path(base_dir))
    if listed is not None and described is not None and listed != described[0]:
        raise ConfigError("joint_names", f"{list(listed)} disagree with robot_description "
                                         f"{described[1].name}: {list(described[0])}")
    a = _section(d, "actuator")
    require_keys("actuator", a, ("B", "K_j", "D_j", "tau_m_max"))
    for k in ("B", "K_j"):
        if k not in a:
            raise ConfigError(f"actuator.{k}", "missing")
    if "tau_m_max" not in a:   # a motor has a torque limit: never assumed absent
        raise ConfigError("actuator.tau_m_max", "missing: the motor torque limit [Nm] (.inf: none, simulation only)")
    actuator = ActuatorParams.create(a["B"], a["K_j"], a.get("D_j", 0.0), a["tau_m_max"], n=n)
    names = listed if listed is not None else (described[0] if described is not None else default_joint_names(n))
    g = _section(d, "gravity", required=False)
    require_keys("gravity", g, ("model", "m", "l", "g"))
    gravity = GravityParams.create(**dict(g), n=n, description=None if described is None else described[1],
                                   joint_names=names)
    plant = _section(d, "plant", required=False)
    bench = _section(d, "bench", required=False)
    return SystemConfig(n, actuator, gravity, plant, names, None if described is None else described[1], bench)


def signal_from_dict(s: Mapping[str, Any]) -> SignalChainParams:
    """``encoder_resolution_arcsec`` is accepted as a convenience for encoders."""
    require_keys("signal", s, ("rate_hz", "encoder_resolution", "encoder_resolution_arcsec",
                               "tau_j_resolution", "fc_qdot", "fc_qddot", "fc_thetadot",
                               "fc_tau_j_dot", "delay_samples"))
    kw = dict(s)
    if "encoder_resolution_arcsec" in kw:
        if "encoder_resolution" in kw:
            raise ConfigError("signal.encoder_resolution", "give encoder_resolution or _arcsec, not both")
        v = kw.pop("encoder_resolution_arcsec")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ConfigError("signal.encoder_resolution_arcsec", f"must be a finite number >= 0, got {v!r}")
        kw["encoder_resolution"] = float(v) * ARCSEC
    for k in ("rate_hz", "encoder_resolution", "tau_j_resolution", "fc_qdot", "fc_qddot",
              "fc_thetadot", "fc_tau_j_dot"):
        if k in kw and kw[k] is not None:
            if isinstance(kw[k], bool) or not isinstance(kw[k], (int, float)):
                raise ConfigError(f"signal.{k}", f"expected a number, got {kw[k]!r}")
            kw[k] = float(kw[k])
    return SignalChainParams(**kw)


def torque_from_dict(t: Mapping[str, Any], actuator: ActuatorParams) -> TorqueGains:
    """Explicit L gains, or ``sigma`` with the tuning rules (46)/(47) -- not both."""
    require_keys("torque", t, ("law", "sigma", "L_d", "L_p", "L_i", "P_w", "I_w", "load_comp", "gravity_ff"))
    if "law" not in t:
        raise ConfigError("torque.law", "missing")
    law = t["law"]
    common = {k: t[k] for k in ("load_comp", "gravity_ff") if k in t}
    explicit = [k for k in ("L_d", "L_p", "L_i") if k in t]
    if "sigma" in t:
        if explicit:
            raise ConfigError(f"torque.{explicit[0]}", "give either sigma (tuning rule) or explicit L gains, not both")
        if law == "svea_tc_vs" and "I_w" in t:
            raise ConfigError("torque.I_w", "svea_tc_vs tuned from sigma sets I_w = sigma*P_w; do not give I_w")
        if law in ("sea_tc_df", "svea_tc_df"):
            for k in ("P_w", "I_w"):
                if k in t:
                    raise ConfigError(f"torque.{k}", f"is not used by {law} (no velocity servo)")
        return gains_from_sigma(law, actuator, t["sigma"], P_w=t.get("P_w"), I_w=t.get("I_w"), **common)
    gains = {k: t[k] for k in ("L_d", "L_p", "L_i", "P_w", "I_w") if k in t}
    return TorqueGains.create(law, **gains, **common, n=actuator.n)


def controller_from_dict(d: Mapping[str, Any], actuator: ActuatorParams) -> ControllerConfig:
    """Validate a controller mapping against the actuator it will drive."""
    require_keys("", d, ("impedance", "torque", "signal", "description"))
    imp = _section(d, "impedance")
    require_keys("impedance", imp, ("K_p", "K_d"))
    for k in ("K_p", "K_d"):
        if k not in imp:
            raise ConfigError(f"impedance.{k}", "missing")
    impedance = ImpedanceGains.create(imp["K_p"], imp["K_d"], n=actuator.n)
    torque = torque_from_dict(_section(d, "torque"), actuator)
    if torque.law in ("svea_tc_df", "svea_tc_vs"):
        zero = np.flatnonzero(actuator.D_j <= 0.0)
        if zero.size:
            raise ConfigError(f"actuator.D_j[{int(zero[0])}]", f"{torque.law} needs a viscous joint (D_j > 0)")
    signal = signal_from_dict(_section(d, "signal", required=False))
    return ControllerConfig(impedance, torque, signal)


def load_system(path: str | Path) -> SystemConfig:
    """Load a system YAML file."""
    try:
        return system_from_dict(load_yaml(path), Path(path).parent)
    except ConfigError as exc:
        raise ConfigError(f"{Path(path).name}: {exc.name}", exc.message) from None


def load_controller(path: str | Path, actuator: ActuatorParams) -> ControllerConfig:
    """Load a controller YAML file for the given actuator."""
    try:
        return controller_from_dict(load_yaml(path), actuator)
    except ConfigError as exc:
        raise ConfigError(f"{Path(path).name}: {exc.name}", exc.message) from None


def resolve_config(path_or_name: str | Path, sub: str) -> Path:
    """A config file given as a path, or as a name (with or without .yaml) under
    ``config/<sub>/`` of the shipped config folder."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    root = config_dir() / sub
    for cand in (root / p, root / f"{p}.yaml"):
        if cand.is_file():
            return cand
    raise ConfigError(str(path_or_name), f"no such config file (looked in the working directory and {root})")


TORQUE_PARAM_KEYS = ("law", "sigma", "L_d", "L_p", "L_i", "P_w", "I_w", "load_comp", "gravity_ff")


def torque_from_params(values: Mapping[str, Any], actuator: ActuatorParams) -> TorqueGains:
    """Torque gains from flat node parameters: ``sigma`` non-empty selects the tuning
    rule (with ``P_w``/``I_w`` for the velocity-servo laws), else the explicit L gains."""
    law = values["law"]
    sigma = list(values.get("sigma") or [])
    common = {k: values[k] for k in ("load_comp", "gravity_ff") if k in values}
    if sigma:
        pw = list(values.get("P_w") or []) or None
        iw = list(values.get("I_w") or []) or None
        return gains_from_sigma(law, actuator, sigma, P_w=pw if law in ("svea_tc_vs", "sea_tc_vs") else None,
                                I_w=iw if law == "sea_tc_vs" else None, **common)
    gains = {k: list(values[k]) for k in ("L_d", "L_p", "L_i", "P_w", "I_w") if list(values.get(k) or [])}
    return TorqueGains.create(law, **gains, **common, n=actuator.n)


def torque_to_params(tg: TorqueGains) -> dict[str, Any]:
    """The flat parameter values that reproduce ``tg`` (inverse of torque_from_params)."""
    out: dict[str, Any] = {"law": tg.law, "load_comp": float(tg.load_comp), "gravity_ff": bool(tg.gravity_ff)}
    out["sigma"] = [] if tg.sigma is None else tg.sigma.tolist()
    for k in ("L_d", "L_p", "L_i", "P_w", "I_w"):
        out[k] = getattr(tg, k).tolist()
    return out
