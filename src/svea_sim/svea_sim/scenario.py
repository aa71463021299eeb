"""Scenario description: reference steps for q_d and external torque pulses.

The main scenario of Sec. V-B is ``config/scenarios/main.yaml``: q_d = -0.2 rad,
a 10 Nm push while the link holds position, then q_d = +0.2 rad into the end stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from svea_control.core import ConfigError
from svea_control.core.config import load_yaml
from svea_control.core.params import as_joint_array, require_keys


@dataclass(frozen=True)
class Step:
    """From time ``t`` on, q_d = ``value``."""

    t: float
    value: np.ndarray


@dataclass(frozen=True)
class Pulse:
    """tau_ext = ``value`` for start <= t < end."""

    start: float
    end: float
    value: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """q_d(t) piecewise constant, tau_ext(t) a sum of rectangular pulses."""

    name: str
    duration: float
    q0: np.ndarray
    q_d_steps: tuple[Step, ...]
    pulses: tuple[Pulse, ...] = field(default_factory=tuple)

    def q_d(self, t: float) -> np.ndarray:
        val = self.q0
        for s in self.q_d_steps:
            if t >= s.t:
                val = s.value
        return val

    def tau_ext(self, t: float) -> np.ndarray:
        out = np.zeros_like(self.q0)
        for p in self.pulses:
            if p.start <= t < p.end:
                out = out + p.value
        return out

    @property
    def last_step_time(self) -> float:
        """Time of the final q_d step (the collision step of the main scenario)."""
        return max((s.t for s in self.q_d_steps), default=0.0)

    def with_duration(self, duration: float) -> "Scenario":
        return Scenario(self.name, duration, self.q0, self.q_d_steps, self.pulses)


def _time(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
        raise ConfigError(name, f"must be a finite time >= 0 s, got {v!r}")
    return float(v)


def scenario_from_dict(d: Mapping[str, Any], n: int) -> Scenario:
    """Validate a scenario mapping for ``n`` joints."""
    require_keys("scenario", d, ("name", "duration", "q0", "q_d", "tau_ext", "description"))
    if "duration" not in d:
        raise ConfigError("scenario.duration", "missing")
    duration = _time("scenario.duration", d["duration"])
    if duration <= 0:
        raise ConfigError("scenario.duration", "must be > 0")
    q0 = as_joint_array("scenario.q0", d.get("q0", 0.0), n)
    steps = []
    for i, s in enumerate(d.get("q_d", []) or []):
        if not isinstance(s, Mapping):
            raise ConfigError(f"scenario.q_d[{i}]", "expected {t: .., value: ..}")
        require_keys(f"scenario.q_d[{i}]", s, ("t", "value"))
        steps.append(Step(_time(f"scenario.q_d[{i}].t", s.get("t")),
                          as_joint_array(f"scenario.q_d[{i}].value", s.get("value"), n)))
    pulses = []
    for i, p in enumerate(d.get("tau_ext", []) or []):
        if not isinstance(p, Mapping):
            raise ConfigError(f"scenario.tau_ext[{i}]", "expected {start: .., end: .., value: ..}")
        require_keys(f"scenario.tau_ext[{i}]", p, ("start", "end", "value"))
        start = _time(f"scenario.tau_ext[{i}].start", p.get("start"))
        end = _time(f"scenario.tau_ext[{i}].end", p.get("end"))
        if end <= start:
            raise ConfigError(f"scenario.tau_ext[{i}].end", f"must be after start ({start:g} s), got {end:g}")
        pulses.append(Pulse(start, end, as_joint_array(f"scenario.tau_ext[{i}].value", p.get("value"), n)))
    steps.sort(key=lambda s: s.t)
    return Scenario(str(d.get("name", "scenario")), duration, q0, tuple(steps), tuple(pulses))


def load_scenario(path: str | Path, n: int) -> Scenario:
    """Load a scenario YAML file."""
    try:
        return scenario_from_dict(load_yaml(path), n)
    except ConfigError as exc:
        raise ConfigError(f"{Path(path).name}: {exc.name}", exc.message) from None
