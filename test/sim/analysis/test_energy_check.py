"""The actuator energy balance against closed-form truths: the ideal impedance
dissipates (G falls by exactly the dissipated energy), a negative damper
generates exactly c * int qdot^2 dt, and is flagged."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from svea_sim.analysis.metrics import energy_check, largest_rise

K_P, K_D, M = 100.0, 5.0, 1.0


def msd(t: np.ndarray, q0: float, q_d: float):
    """Closed-form M qdd + K_D qd + K_P (q - q_d) = 0 from rest at q0."""
    wn = math.sqrt(K_P / M)
    z = K_D / (2 * math.sqrt(K_P * M))
    wd = wn * math.sqrt(1 - z * z)
    e = np.exp(-z * wn * t)
    q = q_d + (q0 - q_d) * e * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    qdot = -(q0 - q_d) * e * (wn / math.sqrt(1 - z * z)) * np.sin(wd * t)
    return q, qdot


def run_of(t, q, qdot, tau_j, q_d):
    col = lambda a: np.asarray(a, float).reshape(-1, 1)  # noqa: E731
    return SimpleNamespace(t=t, q=col(q), qdot=col(qdot), tau_j=col(tau_j), q_d=col(q_d),
                           tau_ext=np.zeros((t.size, 1)))


def test_ideal_impedance_only_dissipates() -> None:
    t = np.linspace(0.0, 4.0, 40001)
    q, qdot = msd(t, 0.0, -0.2)
    tau_j = K_P * (-0.2 - q) - K_D * qdot          # perfect tracking of (6)
    e = energy_check(run_of(t, q, qdot, tau_j, np.full(t.size, -0.2)), np.array([K_P]))
    assert e.passive and e.generated_J <= 1e-9
    # everything the virtual spring held (1/2 K_P 0.2^2 = 2 J) is dissipated by K_D
    dissipated = np.trapezoid(K_D * qdot ** 2, t) if hasattr(np, "trapezoid") else np.trapz(K_D * qdot ** 2, t)
    assert e.segments[0]["final_J"] == pytest.approx(-dissipated, rel=1e-6)
    assert dissipated == pytest.approx(2.0, rel=1e-3)


@pytest.mark.parametrize("c", [20.0, 5.0])
def test_negative_damping_generates_c_int_qdot2(c: float) -> None:
    t = np.linspace(0.0, 5.0, 50001)
    q = 0.01 * np.sin(2 * np.pi * t)
    qdot = 0.01 * 2 * np.pi * np.cos(2 * np.pi * t)
    tau_j = -K_P * q + c * qdot                     # spring plus an energy-generating "damper"
    e = energy_check(run_of(t, q, qdot, tau_j, np.zeros(t.size)), np.array([K_P]))
    truth = c * (0.01 * 2 * np.pi) ** 2 * 2.5       # c * int_0^5 qdot^2 dt
    assert e.generated_J == pytest.approx(truth, rel=1e-3)
    assert e.passive is (truth <= e.tolerance_J)
    assert not e.passive


def test_segments_restart_at_each_q_d_step() -> None:
    t = np.linspace(0.0, 2.0, 2001)
    q_d = np.where(t < 1.0, 0.0, 0.1)
    e = energy_check(run_of(t, np.zeros(t.size), np.zeros(t.size), np.zeros(t.size), q_d), np.array([K_P]))
    assert [s["t_start"] for s in e.segments] == [0.0, 1.0]
    assert e.segments[1]["S_vs_start_J"] == pytest.approx(0.5 * K_P * 0.01)


def test_largest_rise() -> None:
    assert largest_rise(np.array([3.0, 1.0, 2.5, 0.0, 1.0])) == (1.5, 2)
    assert largest_rise(np.array([3.0, 2.0, 1.0]))[0] == 0.0


def test_work_against_gravity_is_stored_not_generated() -> None:
    """The pendulum tau_g = m g l sin q under (6) with perfect tracking, tau_j = tau_pd + tau_g:
    the link moves as the mass-spring-damper (gravity cancels) and only dissipates; the
    1 - cos(0.2) of mgl = 9.81 Nm (0.196 J) it lifts goes into the potential. Left out of the
    port (no gravity model), that work would be energy created."""
    from svea_control.core import GravityParams
    t = np.linspace(0.0, 4.0, 40001)
    q, qdot = msd(t, 0.0, -0.2)
    mgl = 9.81
    tau_j = K_P * (-0.2 - q) - K_D * qdot + mgl * np.sin(q)
    run = run_of(t, q, qdot, tau_j, np.full(t.size, -0.2))
    run.system = SimpleNamespace(gravity=GravityParams.create("pendulum", m=2.0, l=0.5, g=9.81))
    e = energy_check(run, np.array([K_P]))
    assert e.passive and e.generated_J <= 1e-6
    del run.system
    e = energy_check(run, np.array([K_P]))
    assert not e.passive and e.generated_J > e.tolerance_J
