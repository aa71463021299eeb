"""The plant with coupled links (plant.link_dynamics: urdf): the flexible-joint arm (3)-(5)
against an independent integration of the hand-derived two-link equations, its energy,
its rest under gravity, the one-link case against the decoupled plant, and the file checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from svea_control.core import ActuatorParams, ConfigError, NoGravity, PendulumGravity, make_gravity
from svea_control.core.config import load_system, resolve_config, system_from_dict
from svea_control.core.gravity import UrdfGravity
from svea_sim.joint import SimulatedJoint
from svea_sim.plant import FJRPlant, PlantParams

# config/robots/planar2.urdf, as test/control/core/test_rigid_body.py derives it
M1, M2, L1, LC1, LC2, G = 2.0, 1.5, 0.5, 0.25, 0.25, 9.81
I1, I2 = 0.0416667, 0.03125


def planar2_system(**plant):
    d = {"joints": 2, "robot_description": "planar2",
         "actuator": {"B": [1.62, 0.8], "K_j": [400.0, 250.0], "D_j": [10.0, 4.0], "tau_m_max": 100.0},
         "gravity": {"model": "urdf", "g": G},
         "plant": {"link_dynamics": "urdf", "D_l": 0.0, "motor_coulomb": 0.0, "motor_viscous": 0.0, **plant}}
    return system_from_dict(d)


def plant_of(system) -> FJRPlant:
    return FJRPlant(system.actuator, PlantParams.from_system(system), make_gravity(system.gravity))


def hand_rhs(a: ActuatorParams, D_l, D_m):
    """(3)-(5) of the planar arm written out: M(q) and C(q, qdot) qdot by hand, viscous friction only."""
    A, B_ = G * (M1 * LC1 + M2 * L1), G * M2 * LC2

    def f(t, z, tau_m, tau_ext):
        q, qd, th, thd = z[0:2], z[2:4], z[4:6], z[6:8]
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        m11 = I1 + M1 * LC1**2 + I2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
        m12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
        M = np.array([[m11, m12], [m12, I2 + M2 * LC2**2]])
        h = M2 * L1 * LC2 * s2
        cqd = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
        s1, s12 = math.sin(q[0]), math.sin(q[0] + q[1])
        tg = np.array([A * s1 + B_ * s12, B_ * s12])
        tj = a.K_j * (th - q) + a.D_j * (thd - qd)
        qdd = np.linalg.solve(M, tj + tau_ext - D_l * qd - cqd - tg)
        thdd = (tau_m - tj - D_m * thd) / a.B
        return np.concatenate([qd, qdd, thd, thdd])

    return f


def test_the_arm_moves_as_the_hand_derived_equations_say():
    s = planar2_system(D_l=0.05, motor_viscous=2.0)
    p = plant_of(s)
    rhs = hand_rhs(s.actuator, 0.05, 2.0)
    x = np.array([[0.3, -0.4], [0.5, 1.0], [0.35, -0.3], [0.0, 0.5]])   # rows q, qdot, theta, thetadot
    T, h = 1.0 / 1000.0, 1.0 / 4000.0
    z = np.concatenate([x[0], x[1], x[2], x[3]])
    for k in range(500):                                       # half a second, tau_m changing every period
        tau_m = np.array([8.0 * math.sin(7.0 * k * T), -3.0 + 0.01 * k])
        tau_ext = np.array([0.0, 2.0 if 100 <= k < 200 else 0.0])
        x = p.step(x, tau_m, tau_ext, h, 4)
        z = solve_ivp(rhs, (0.0, T), z, args=(tau_m, tau_ext), rtol=1e-11, atol=1e-12, method="DOP853").y[:, -1]
    np.testing.assert_allclose(x.ravel(), z.reshape(4, 2).ravel(), atol=2e-7)
    assert abs(x[0, 0] - 0.3) > 0.05                          # it moved


def _free_arm(end_stop: dict) -> FJRPlant:
    """The arm without friction, damping or input: nothing but springs, inertia and gravity."""
    return plant_of(system_from_dict({"joints": 2, "robot_description": "planar2",
                                      "actuator": {"B": 1.62, "K_j": 400.0, "D_j": 0.0, "tau_m_max": 100.0},
                                      "gravity": {"model": "urdf"},
                                      "plant": {"link_dynamics": "urdf", "end_stop": end_stop}}))


def _energy_drift(p: FJRPlant, h: float) -> tuple[float, float]:
    x = np.array([[1.0, 0.1], [0.0, 3.0], [1.05, 0.1], [0.0, 3.0]])
    e0, zero, top = p.energy(x), np.zeros(2), -math.inf
    for _ in range(1000):                                       # 1 s: the links whirl, joint_b swings round
        x = p.step(x, zero, zero, h, int(round(1e-3 / h)))
        top = max(top, float(x[0, 1]))
    return abs(p.energy(x) - e0), top


def test_without_friction_or_input_the_stored_energy_stays():
    # the links' kinetic energy and gravity potential, the motors', the joint springs: 8.3 J of
    # potential alone; RK4 keeps their sum to 1e-11 J over 1 s
    drift, _ = _energy_drift(_free_arm({}), 1e-4)
    assert drift < 1e-9
    # with an end stop the force has a kink at contact (RK4's order drops there): the energy
    # still stays, and converges as the step shrinks
    stop = {"position": [0.0, 0.2], "stiffness": [0.0, 5000.0], "side": "upper"}
    d1, top = _energy_drift(_free_arm(stop), 1e-4)
    d2, _ = _energy_drift(_free_arm(stop), 5e-5)
    assert top > 0.2 and d1 < 2e-4 and d2 < d1 / 4


def test_at_rest_under_gravity_the_arm_stays_when_the_motors_hold_tau_g():
    s = planar2_system(motor_coulomb=12.0, motor_viscous=10.0)
    p = plant_of(s)
    q0 = np.array([0.7, -0.4])
    x0 = p.rest_state(q0)
    tg = p.gravity.tau_g(q0)
    np.testing.assert_allclose(p.tau_j(x0), tg, rtol=1e-12)      # the springs carry the links
    j = SimulatedJoint(p, 1000.0, q0)
    for _ in range(1000):
        j.write(tg)
    np.testing.assert_allclose(j.x, x0, atol=1e-10)


PENDULUM_URDF = """<robot name="pend"><link name="base"/>
<link name="rod"><inertial><origin xyz="0 0 -0.5"/><mass value="2.0"/>
<inertia ixx="0.5" ixy="0" ixz="0" iyy="1.0" iyz="0" izz="0.5"/></inertial></link>
<joint name="joint1" type="revolute"><parent link="base"/><child link="rod"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="100" velocity="2"/></joint></robot>"""


def test_one_link_from_a_urdf_is_the_decoupled_pendulum(tmp_path):
    """M = I_yy + m l^2 = 1.5 kg m^2 and m g l sin q with m = 2, l = 0.5: pendulum_svea's plant."""
    (tmp_path / "pend.urdf").write_text(PENDULUM_URDF)
    d = {"joints": 1, "robot_description": str(tmp_path / "pend.urdf"),
         "actuator": {"B": 1.62, "K_j": 400.0, "D_j": 10.0, "tau_m_max": 100.0},
         "gravity": {"model": "urdf", "g": 9.81},
         "plant": {"link_dynamics": "urdf", "D_l": 0.01, "motor_coulomb": 12.0, "motor_viscous": 10.0,
                   "end_stop": {"position": 0.3, "stiffness": 1e4}}}
    coupled = plant_of(system_from_dict(d, tmp_path))
    flat = dict(d, gravity={"model": "pendulum", "m": 2.0, "l": 0.5, "g": 9.81},
                plant={**{k: v for k, v in d["plant"].items() if k != "link_dynamics"}, "M": 1.5})
    sf = system_from_dict(flat, tmp_path)
    decoupled = FJRPlant(sf.actuator, PlantParams.from_system(sf), make_gravity(sf.gravity))
    assert isinstance(coupled.gravity, UrdfGravity) and isinstance(decoupled.gravity, PendulumGravity)
    assert coupled.params.M == pytest.approx([1.5]) and coupled.substeps_for(1e-3) == decoupled.substeps_for(1e-3)
    ja, jb = (SimulatedJoint(pl, 1000.0, np.array([-0.2])) for pl in (coupled, decoupled))
    for k in range(3000):                                       # lifted, pushed into the stop at 0.3 rad
        u = np.array([30.0 if k < 1500 else -5.0])
        ja.write(u)
        jb.write(u)
    np.testing.assert_allclose(ja.x, jb.x, rtol=1e-9, atol=1e-9)
    assert ja.x[0, 0] > 0.3 - 0.01


def test_plant_files_are_checked():
    with pytest.raises(ConfigError, match="plant.M.*link_dynamics urdf takes the link inertias"):
        planar2_system(M=1.0)
        plant_of(planar2_system(M=1.0))
    with pytest.raises(ConfigError, match="plant.link_dynamics.*expected one of decoupled, urdf, got 'rigid'"):
        PlantParams.from_dict({"M": 1.0, "link_dynamics": "rigid"}, 1)
    with pytest.raises(ConfigError, match="plant.link_dynamics.*urdf needs the system's robot_description"):
        PlantParams.from_dict({"link_dynamics": "urdf"}, 2)
    s = planar2_system()
    pend = system_from_dict({**{"joints": 2, "robot_description": "planar2",
                                "actuator": {"B": 1.62, "K_j": 400.0, "tau_m_max": 100.0}},
                             "gravity": {"model": "pendulum", "m": 1.0, "l": 0.5},
                             "plant": {"link_dynamics": "urdf"}})
    with pytest.raises(ConfigError, match="gravity.model.*pendulum is a per-joint model"):
        PlantParams.from_system(pend)
    # the links' gravity is the only one the coupled plant takes
    with pytest.raises(ConfigError, match="gravity.*take tau_g from their description, got PendulumGravity"):
        FJRPlant(s.actuator, PlantParams.from_system(s), PendulumGravity(np.ones(2), np.ones(2)))
    with pytest.raises(ConfigError, match="the links have gravity g 9.81 and the given model none"):
        FJRPlant(s.actuator, PlantParams.from_system(s), NoGravity())
    flat = load_system(resolve_config("planar2_svea", "systems"))
    assert flat.gravity.model == "urdf" and plant_of(flat).links is not None


def test_the_float_kernel_is_rk4_on_the_plants_array_right_hand_side():
    """The joint's integrator (coupled_stepper, floats around aba) against classical RK4
    written here on FJRPlant.derivative, with an end stop in contact, friction, the
    Stribeck-free Coulomb term and a current loop's lag."""
    s = planar2_system(D_l=0.05, motor_coulomb=3.0, motor_viscous=2.0, coulomb_velocity=0.05,
                       end_stop={"position": [0.0, 0.25], "stiffness": [0.0, 3000.0], "damping": [0.0, 20.0],
                                 "side": "upper"})
    p = plant_of(s)
    x = np.array([[0.3, 0.2], [0.5, 3.0], [0.35, 0.22], [0.0, 3.0]])
    tau_m, tau_ext, h, m = np.array([6.0, -2.0]), np.array([0.5, 0.0]), 2.5e-4, 4
    du, eh = np.array([3.0, -1.0]), np.array([0.9, 0.95])

    def rk4(x, du):
        for _ in range(m):
            u1 = tau_m + du
            du = du * eh
            u2 = tau_m + du
            du = du * eh
            u3 = tau_m + du
            k1 = p.derivative(x, u1, tau_ext)
            k2 = p.derivative(x + 0.5 * h * k1, u2, tau_ext)
            k3 = p.derivative(x + 0.5 * h * k2, u2, tau_ext)
            k4 = p.derivative(x + h * k3, u3, tau_ext)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x
    top = -math.inf
    for _ in range(200):
        want = rk4(x, du)
        got = np.array(p.advance(x.T.tolist(), tau_m.tolist(), tau_ext.tolist(), h, m, du.tolist(), eh.tolist())).T
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        x = got
        top = max(top, float(x[0, 1]))
    assert top > 0.25                                         # the stop was in contact
