"""The rigid-body link model of (3) from a URDF (Pinocchio), against the two-link planar
arm's dynamics derived by hand, and its gravity model's derivatives."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from svea_control.core import ConfigError, GravityParams, make_gravity
from svea_control.core.config import load_system, resolve_config
from svea_control.core.rigid_body import RigidBodyModel, rigid_body_model
from svea_control.core.robot_description import resolve_description

# config/robots/planar2.urdf: uniform rods, hanging down at q = 0, both axes +y
M1, M2, L1, LC1, LC2, G = 2.0, 1.5, 0.5, 0.25, 0.25, 9.81
I1, I2 = 0.0416667, 0.03125                 # about the centres of mass, as the file has them
A, B = G * (M1 * LC1 + M2 * L1), G * M2 * LC2
NAMES = ("joint_a", "joint_b")


def planar2() -> Path:
    return resolve_description("planar2")


def hand_M(q):
    c2 = math.cos(q[1])
    m11 = I1 + M1 * LC1**2 + I2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
    m12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
    return np.array([[m11, m12], [m12, I2 + M2 * LC2**2]])


def hand_Cqd(q, qd):
    h = M2 * L1 * LC2 * math.sin(q[1])
    return np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])


def hand_tau_g(q):
    s1, s12 = math.sin(q[0]), math.sin(q[0] + q[1])
    return np.array([A * s1 + B * s12, B * s12])


def hand_tau_g_dot(q, qd):
    c1, c12, w = math.cos(q[0]), math.cos(q[0] + q[1]), qd[0] + qd[1]
    return np.array([A * c1 * qd[0] + B * c12 * w, B * c12 * w])


def hand_tau_g_ddot(q, qd, qdd):
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
    w, wd = qd[0] + qd[1], qdd[0] + qdd[1]
    t2 = B * (c12 * wd - s12 * w * w)
    return np.array([A * (c1 * qdd[0] - s1 * qd[0] ** 2) + t2, t2])


RNG = np.random.default_rng(7)
STATES = [(RNG.uniform(-3, 3, 2), RNG.uniform(-4, 4, 2), RNG.uniform(-20, 20, 2)) for _ in range(20)]


def test_mass_matrix_coriolis_and_gravity_are_the_planar_arms():
    m = RigidBodyModel(planar2(), NAMES)
    for q, qd, _ in STATES:
        np.testing.assert_allclose(m.mass_matrix(q), hand_M(q), rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(m.coriolis(q, qd), hand_Cqd(q, qd), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(m.tau_g(q), hand_tau_g(q), rtol=1e-12, atol=1e-12)
    # hanging straight down nothing pulls; arm horizontal the shoulder carries 15.94 Nm
    np.testing.assert_allclose(m.tau_g(np.zeros(2)), 0.0, atol=1e-12)
    np.testing.assert_allclose(m.tau_g(np.array([math.pi / 2, 0.0])), [15.94125, 3.67875], rtol=1e-12)


def test_forward_dynamics_solves_3():
    m = RigidBodyModel(planar2(), NAMES)
    for q, qd, tau in STATES:
        qdd = m.forward_dynamics(q, qd, tau)
        np.testing.assert_allclose(hand_M(q) @ qdd + hand_Cqd(q, qd) + hand_tau_g(q), tau, rtol=1e-6, atol=1e-6)


def test_energies_kinetic_is_half_qd_M_qd_and_the_potential_gradient_is_tau_g():
    m = RigidBodyModel(planar2(), NAMES)
    h = 1e-6
    for q, qd, _ in STATES[:8]:
        assert m.kinetic_energy(q, qd) == pytest.approx(0.5 * qd @ hand_M(q) @ qd, rel=1e-6)
        grad = [(m.potential_energy(q + h * e) - m.potential_energy(q - h * e)) / (2 * h) for e in np.eye(2)]
        np.testing.assert_allclose(grad, hand_tau_g(q), rtol=1e-6, atol=1e-6)


def test_gravity_derivatives_are_the_hand_derived_ones():
    m = RigidBodyModel(planar2(), NAMES)
    for q, qd, qdd in STATES:
        np.testing.assert_allclose(m.tau_g_dot(q, qd), hand_tau_g_dot(q, qd), rtol=1e-10, atol=1e-10)
        # the second term is a central difference of the analytic Jacobian: 1e-7 of its scale
        scale = A * (abs(qdd).sum() + (qd**2).sum())
        np.testing.assert_allclose(m.tau_g_ddot(q, qd, qdd), hand_tau_g_ddot(q, qd, qdd), atol=1e-7 * scale)
    q = np.array([0.3, -0.2])
    np.testing.assert_allclose(m.tau_g_ddot(q, np.zeros(2), np.zeros(2)), 0.0, atol=1e-15)


def test_the_gravity_model_of_a_system_file_is_the_descriptions():
    s = load_system(resolve_config("planar2_svea", "systems"))
    assert s.gravity.model == "urdf" and s.gravity.joint_names == NAMES
    g = make_gravity(s.gravity)
    q, qd, qdd = STATES[3]
    np.testing.assert_allclose(g.tau_g(q), hand_tau_g(q), rtol=1e-12)
    np.testing.assert_allclose(g.tau_g_dot(q, qd), hand_tau_g_dot(q, qd), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(g.tau_g_ddot(q, qd, qdd), hand_tau_g_ddot(q, qd, qdd), atol=1e-5)
    # a weaker g scales it
    g2 = make_gravity(GravityParams.create("urdf", g=1.62, n=2, description=planar2(), joint_names=NAMES))
    np.testing.assert_allclose(g2.tau_g(q), hand_tau_g(q) * 1.62 / G, rtol=1e-12)


def test_svea_joint_order_is_kept_whatever_pinocchios_order():
    fwd, rev = RigidBodyModel(planar2(), NAMES), RigidBodyModel(planar2(), NAMES[::-1])
    q, qd, tau = STATES[5]
    p = [1, 0]
    np.testing.assert_allclose(rev.tau_g(q[p]), fwd.tau_g(q)[p], rtol=1e-12)
    np.testing.assert_allclose(rev.mass_matrix(q[p]), fwd.mass_matrix(q)[np.ix_(p, p)], rtol=1e-12)
    np.testing.assert_allclose(rev.forward_dynamics(q[p], qd[p], tau[p]), fwd.forward_dynamics(q, qd, tau)[p],
                               rtol=1e-10)
    np.testing.assert_allclose(rev.tau_g_ddot(q[p], qd[p], tau[p]), fwd.tau_g_ddot(q, qd, tau)[p], rtol=1e-7)


def test_models_share_the_parsed_file_but_not_their_data():
    a, b = rigid_body_model(planar2(), NAMES), rigid_body_model(planar2(), NAMES)
    assert a.model is b.model and a.data is not b.data
    q = np.array([0.4, 0.1])
    a.tau_g(q)
    np.testing.assert_allclose(b.tau_g(-q), -hand_tau_g(q), rtol=1e-12)


CONTINUOUS = """<robot name="wheel"><link name="base"/><link name="w">
<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
<joint name="spin" type="continuous"><parent link="base"/><child link="w"/><axis xyz="0 0 1"/></joint></robot>"""


def test_bad_descriptions_are_refused_with_the_reason(tmp_path):
    p = tmp_path / "wheel.urdf"
    p.write_text(CONTINUOUS)
    with pytest.raises(ConfigError, match="'spin' has 2 coordinates.*continuous joint needs limits"):
        RigidBodyModel(p, ("spin",))
    with pytest.raises(ConfigError, match=r"moving joints \['joint_a', 'joint_b'\] are not the system's \['joint_a'\]"):
        RigidBodyModel(planar2(), ("joint_a",))
    with pytest.raises(ConfigError, match="urdf.*needs robot_description"):
        GravityParams.create("urdf", n=2)
    with pytest.raises(ConfigError, match="gravity.m.*give only g"):
        GravityParams.create("urdf", m=1.0, n=2, description=planar2(), joint_names=NAMES)


def test_joint_inertia_bounds_are_the_range_of_M_jj_over_the_limits():
    """M_aa = 0.6667 + 0.375 cos q_b over q_b in [-pi, pi]: 0.2917 to 1.0417; M_bb = 0.125 always."""
    lo, hi = RigidBodyModel(planar2(), NAMES).joint_inertia_bounds()
    base = I1 + M1 * LC1**2 + I2 + M2 * (L1**2 + LC2**2)
    np.testing.assert_allclose(lo, [base - 2 * M2 * L1 * LC2, I2 + M2 * LC2**2], rtol=1e-3)
    np.testing.assert_allclose(hi, [base + 2 * M2 * L1 * LC2, I2 + M2 * LC2**2], rtol=1e-6)



# The identified model of config/robots/lwr7.urdf's source (Gaz et al. 2019): its gravity
# vector, from the dynamic coefficients (the authors' get_GravityVector.m, g0 = 9.80665), for
# joints 2, 3, 4, 6 and 7 at six poses (joint 1's axis is vertical: 0; joint 5's is left out)
LWR7_POSES = [[0, -0.785, 0, -2.356, 0, 1.571, 0.785], [0.0, 0.0, 0.0, -0.1, 0.0, 0.1, 0.0],
              [1.2, 0.9, -0.7, -1.5, 2.0, 2.5, -1.0], [-2.0, -1.2, 2.2, -2.8, -1.4, 0.4, 2.3],
              [0.5, 1.5, 0.3, -0.8, 0.9, 3.2, 0.0], [-0.3, -1.6, -2.5, -2.0, 2.6, 1.0, -2.6]]
LWR7_IDENTIFIED_TAU_G = [[-1.750219, -0.668005, 18.524992, 1.671384, 0.0],
                         [-5.188806, 0.0, -1.499178, 1.685878, 0.0],
                         [-40.136707, -13.091685, 14.997166, 0.792274, -0.033513],
                         [17.808179, -12.73397, -4.659762, -0.909134, -0.016679],
                         [-48.124095, 3.641289, 16.583623, 1.212568, -0.044206],
                         [28.150307, 15.482614, -1.885283, -1.007506, -0.054779]]


def test_lwr7_has_the_identified_gravity_of_its_source():
    """The URDF is the paper's retrieved physical parameters, which reproduce its identified
    dynamic coefficients closely (within 0.25 Nm of up to 48 Nm here), not exactly."""
    names = tuple(f"joint{i}" for i in range(1, 8))
    m = RigidBodyModel(resolve_description("lwr7"), names, g=9.80665)
    for q, ref in zip(LWR7_POSES, LWR7_IDENTIFIED_TAU_G):
        tg = m.tau_g(np.array(q))
        assert abs(tg[0]) < 1e-12
        np.testing.assert_allclose(tg[[1, 2, 3, 5, 6]], ref, atol=0.25)
    # and it is a rigid body: M(q) symmetric positive definite, the links' masses 16.1 kg
    M = m.mass_matrix(np.array(LWR7_POSES[2]))
    assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)
    assert sum(m.model.inertias[i].mass for i in range(1, 8)) == pytest.approx(16.062, abs=1e-3)
