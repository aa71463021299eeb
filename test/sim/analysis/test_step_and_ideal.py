"""Step metrics and the ideal-impedance simulation against the closed-form
second-order response."""

from __future__ import annotations

import math

import numpy as np
import pytest

from svea_control.core.params import ImpedanceGains
from svea_sim.analysis.ideal import ideal_impedance_response
from svea_sim.analysis.metrics import step_response
from svea_sim.plant import PlantParams

from test_energy_check import K_D, K_P, msd


def test_overshoot_is_the_closed_form() -> None:
    t = np.linspace(0.0, 5.0, 100001)
    q, _ = msd(t, 0.0, -0.2)
    z = K_D / (2 * math.sqrt(K_P))
    r = step_response(t, q, 0.0, 5.0, 0.0, -0.2)
    assert r.overshoot_percent == pytest.approx(100 * math.exp(-math.pi * z / math.sqrt(1 - z * z)), rel=1e-4)
    # settling into 2 %: within one damped half-period of the envelope bound
    bound = -math.log(0.02 * math.sqrt(1 - z * z)) / (z * math.sqrt(K_P))
    half_period = math.pi / (math.sqrt(K_P) * math.sqrt(1 - z * z))
    assert bound - half_period <= r.settling_time_s <= bound
    assert abs(r.final_error) < 1e-3


def test_never_settles_is_nan() -> None:
    t = np.linspace(0, 1, 101)
    assert math.isnan(step_response(t, np.zeros(101), 0.0, 1.0, 0.0, 1.0).settling_time_s)


def test_ideal_response_equals_closed_form() -> None:
    plant = PlantParams.from_dict({"M": 1.0, "D_l": 0.0, "motor_coulomb": 0.0, "motor_viscous": 0.0,
                                   "end_stop": {"position": 0.0, "stiffness": 0.0, "damping": 0.0,
                                                "side": "upper", "bilateral": False}}, 1)
    t = np.arange(0, 3000) / 1000.0
    q_id, qd_id = ideal_impedance_response(t, np.array([0.0]), np.array([0.0]), np.full((t.size, 1), -0.2),
                                           np.zeros((t.size, 1)), ImpedanceGains.create([K_P], [K_D], n=1), plant)
    q, qdot = msd(t, 0.0, -0.2)
    assert np.max(np.abs(q_id[:, 0] - q)) < 1e-9
    assert np.max(np.abs(qd_id[:, 0] - qdot)) < 1e-8
