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

from .params import ConfigError
from .config import load_yaml
from .params import as_joint_array, require_keys


def seconds_to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds (rounded)."""
    return int(round(float(t) * 1e9))


def cycle_stamp_ns(k: int, rate_hz: float) -> int:
    """Stamp of control cycle ``k`` at ``rate_hz``: round(k * 1e9 / rate), computed
    the same way by the simulator and the plant node."""
    return int(round(k * 1e9 / rate_hz))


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
        """q_d at time ``t`` [s] (see :meth:`q_d_ns`)."""
        return self.q_d_ns(seconds_to_ns(t))

    def tau_ext(self, t: float) -> np.ndarray:
        """tau_ext at time ``t`` [s] (see :meth:`tau_ext_ns`)."""
        return self.tau_ext_ns(seconds_to_ns(t))

    def q_d_ns(self, ns: int) -> np.ndarray:
        """q_d at integer-nanosecond time ``ns``: the last step with t <= ns, else q0.

        Times are compared in integer nanoseconds, as the ROS nodes compare message
        stamps, so that the offline simulator and the node graph switch on the same cycle.
        """
        val = self.q0
        for s in self.q_d_steps:
            if ns >= seconds_to_ns(s.t):
                val = s.value
        return val

    def tau_ext_ns(self, ns: int) -> np.ndarray:
        """Sum of the pulses with start <= ns < end (integer nanoseconds)."""
        out = np.zeros_like(self.q0)
        for p in self.pulses:
            if seconds_to_ns(p.start) <= ns < seconds_to_ns(p.end):
                out = out + p.value
        return out

    def q_d_events(self) -> list[tuple[int, np.ndarray]]:
        """q_d as timed set-points (ns, value), in time order."""
        return [(seconds_to_ns(s.t), s.value) for s in self.q_d_steps]

    def tau_ext_events(self) -> list[tuple[int, np.ndarray]]:
        """tau_ext as piecewise-constant timed set-points (ns, value), in time order."""
        times = sorted({seconds_to_ns(p.start) for p in self.pulses} | {seconds_to_ns(p.end) for p in self.pulses})
        return [(ns, self.tau_ext_ns(ns)) for ns in times]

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
    for key in ("q_d", "tau_ext"):
        raw = d.get(key, []) or []
        if not isinstance(raw, (list, tuple)):
            raise ConfigError(f"scenario.{key}", f"expected a list of timed entries, got {raw!r}")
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
