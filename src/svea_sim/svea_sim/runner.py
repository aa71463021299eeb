"""Build a simulation from the shipped configs, run it, and summarise it."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from svea_control.core import ImpedanceGains, exact_check, make_gravity, sufficient_condition
from svea_control.core.config import ControllerConfig, SystemConfig, load_controller, load_system, resolve_config
from svea_control.core.tuning import gains_from_sigma

from .metrics import collision_verdict
from .bench_model import BenchParams
from .plant import PlantParams
from .scenario import Scenario, load_scenario
from svea_control.core.observer import ObserverParams

from .simulator import ProgressFn, SimResult, Simulation

COLLISION_CONTROLLER = {"svea": "sim_svea_tc_df.yaml", "sea": "sim_sea_tc_df_kd20.yaml"}


@dataclass(frozen=True)
class Setup:
    """A loaded, validated closed loop plus its scenario."""

    system: SystemConfig
    controller: ControllerConfig
    scenario: Scenario
    names: dict[str, str]

    def simulation(self, observer: ObserverParams | None = None) -> Simulation:
        """The closed loop; with ``observer``, the torque node's passivity observer in it."""
        grav = make_gravity(self.system.gravity)
        plant = PlantParams.from_system(self.system)
        c = self.controller
        return Simulation(self.system.actuator, plant, c.impedance, c.torque, c.signal, grav, observer=observer,
                          bench=BenchParams.from_dict(self.system.bench, self.system.n, plant.F_c))


def load_setup(system: str | Path, controller: str | Path, scenario: str | Path) -> Setup:
    """Load the three YAML files (paths, or names relative to the config folder)."""
    sys_p, ctl_p, scn_p = (resolve_config(system, "systems"), resolve_config(controller, "controllers"),
                           resolve_config(scenario, "scenarios"))
    s = load_system(sys_p)
    c = load_controller(ctl_p, s.actuator)
    return Setup(s, c, load_scenario(scn_p, s.n), {"system": sys_p.name, "controller": ctl_p.name,
                                                  "scenario": scn_p.name})


def with_overrides(setup: Setup, *, K_d: float | None = None, K_p: float | None = None,
                   sigma: float | None = None, duration: float | None = None) -> Setup:
    """Replace impedance gains / sigma / duration (re-validated)."""
    c = setup.controller
    imp = c.impedance
    if K_d is not None or K_p is not None:
        imp = ImpedanceGains.create(K_p if K_p is not None else imp.K_p, K_d if K_d is not None else imp.K_d,
                                    n=setup.system.n)
    tg = c.torque
    if sigma is not None:
        tg = gains_from_sigma(tg.law, setup.system.actuator, sigma, P_w=tg.P_w if tg.P_w.any() else None,
                              I_w=tg.I_w if tg.law == "sea_tc_vs" else None, load_comp=tg.load_comp,
                              gravity_ff=tg.gravity_ff)
    scen = setup.scenario if duration is None else setup.scenario.with_duration(duration)
    return dataclasses.replace(setup, controller=ControllerConfig(imp, tg, c.signal), scenario=scen)


def verdict_summary(setup: Setup) -> dict[str, Any]:
    """Both passivity verdicts of the configured gains (for reporting, not for judging the run)."""
    c = setup.controller
    cond = sufficient_condition(setup.system.actuator, c.impedance, c.torque)
    ex = exact_check(setup.system.actuator, c.impedance, c.torque)
    return {"sufficient_condition": cond.satisfied, "condition_margin": cond.margin if math.isfinite(cond.margin) else None,
            "worst_condition": cond.worst, "hurwitz": ex.hurwitz, "positive_real": ex.positive_real}


def _joint_summary(setup: Setup, r: SimResult, j: int) -> dict[str, Any]:
    """The verdict and response figures of joint ``j`` after the collision."""
    t_c = setup.scenario.last_step_time
    v = collision_verdict(r, t_c, joint=j)
    pre = r.window(1.0, t_c)
    hold = r.window(t_c - 0.5, t_c)
    return {
        "stable_after_collision": v.stable,
        "saturation_fraction_after_collision": v.saturation_fraction,
        "final_saturation_fraction": v.final_saturation_fraction,
        "final_peak_to_peak": v.final_peak_to_peak,
        "growth_rate_after_collision": v.growth_rate if math.isfinite(v.growth_rate) else None,
        "bounce_peaks": v.bounce_peaks,
        "saturation_fraction_before_collision": float(r.saturated[pre, j].mean()) if pre.any() else 0.0,
        "q_before_collision": float(np.mean(r.q[hold, j])) if hold.any() else None,
        "max_abs_qddot_error": float(np.max(np.abs(r.qddot_c[:, j] - r.qddot[:, j]))),
    }


def collision_summary(setup: Setup, r: SimResult, wall_time: float) -> dict[str, Any]:
    """The JSON summary of a main-scenario run; the verdict comes from the response.

    One joint: its verdict and figures.  N joints: ``joints`` has them per joint name, the
    run is stable when every joint is, and the top-level figures are those of the joint
    judged worst (``judged_joint``: the first unstable one, else the highest first bounce)."""
    c = setup.controller
    per = [_joint_summary(setup, r, j) for j in range(setup.system.n)]
    worst = next((j for j, p in enumerate(per) if not p["stable_after_collision"]),
                 max(range(len(per)), key=lambda j: per[j]["bounce_peaks"][0] if per[j]["bounce_peaks"] else 0.0))
    out: dict[str, Any] = {
        "law": c.torque.law,
        "K_p": float(c.impedance.K_p[0]), "K_d": float(c.impedance.K_d[0]),
        "sigma": None if c.torque.sigma is None else float(c.torque.sigma[0]),
        "gains": {k: float(getattr(c.torque, k)[0]) for k in ("L_d", "L_p", "L_i", "P_w", "I_w")},
        "configs": setup.names,
        "t_collision": setup.scenario.last_step_time,
        **per[worst],
    }
    if setup.system.n > 1:
        out["stable_after_collision"] = all(p["stable_after_collision"] for p in per)
        out["judged_joint"] = setup.system.joint_names[worst]
        out["joints"] = {nm: {"K_p": float(c.impedance.K_p[j]), "K_d": float(c.impedance.K_d[j]), **per[j]}
                         for j, nm in enumerate(setup.system.joint_names)}
    out["passivity"] = verdict_summary(setup)
    out["simulated_seconds"] = float(r.t[-1] + (r.t[1] - r.t[0])) if r.t.size > 1 else 0.0
    out["wall_time_s"] = wall_time
    return out


def run_setup(setup: Setup, *, ideal: bool = False, progress: ProgressFn | None = None) -> SimResult:
    sim = setup.simulation()
    return sim.run_ideal(setup.scenario, progress=progress) if ideal else sim.run(setup.scenario, progress=progress)
