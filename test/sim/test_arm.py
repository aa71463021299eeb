"""Theorem 1 on the coupled two-link arm (config/systems/planar2_svea.yaml): the torque
loop tracks tau_j - tau_g as (19) says on each joint, the port is passive, the arm holds a
pose against gravity, and joint_b's collision with its end stop dies down while joint_a
holds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml
from scipy import signal

from svea_control.core import torque_loop_tf
from svea_control.core.config import resolve_config
from svea_control.core.observer import ObserverParams
from svea_sim.metrics import collision_verdict
from svea_sim.runner import load_setup, with_overrides


@pytest.fixture(scope="module")
def frictionless_arm(tmp_path_factory):
    """planar2_svea without motor friction: (19) is derived for the model (3)-(5)."""
    d = yaml.safe_load(resolve_config("planar2_svea", "systems").read_text())
    d["plant"].update(motor_coulomb=0.0, motor_viscous=0.0)
    d["robot_description"] = str(resolve_config("planar2_svea", "systems").parent.parent / "robots" / "planar2.urdf")
    p = tmp_path_factory.mktemp("sys") / "planar2_frictionless.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return str(p)


def _tracking_error(system: str, gravity_ff: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per joint, over the lift and the push, ideal mode (exact signals, continuous rate):
    max |(tau_j - tau_g) - T(s) tau_pd| with T(s) of (19), the same away from the two steps
    of tau_pd (q_d at 0 s, the push at 2 s: lsim interpolates a step linearly over a sample,
    which is an error of the reference, not of the loop), and max |tau_pd| for scale."""
    st = with_overrides(load_setup(system, "sim_svea_tc_df", "planar2_main"), duration=3.0)
    tg = st.controller.torque
    if not gravity_ff:
        st = dataclasses.replace(st, controller=dataclasses.replace(
            st.controller, torque=dataclasses.replace(tg, gravity_ff=False)))
    sim = st.simulation()
    r = sim.run_ideal(st.scenario, dt=2e-4)
    tau_g = np.array([sim.gravity.tau_g(q) for q in r.q])
    tau_pd = r.tau_d - tau_g                          # (6): tau_d = PD + tau_g
    smooth = ~((r.t < 0.05) | ((r.t >= 2.0) & (r.t < 2.05)))
    err, err_smooth, scale = np.zeros(2), np.zeros(2), np.zeros(2)
    for j in range(2):
        T = torque_loop_tf(st.system.actuator, tg, j)
        _, y, _ = signal.lsim((T.num[::-1], T.den[::-1]), tau_pd[:, j], r.t)
        e = np.abs(r.tau_j[:, j] - tau_g[:, j] - y)
        err[j], err_smooth[j], scale[j] = e.max(), e[smooth].max(), np.max(np.abs(tau_pd[:, j]))
    return err, err_smooth, scale


def test_theorem_1_on_the_coupled_arm_each_joint_tracks_tau_j_minus_tau_g_as_19_says(frictionless_arm):
    err, smooth, scale = _tracking_error(frictionless_arm, gravity_ff=True)
    assert np.all(scale > 10.0)                       # both joints lift against gravity
    assert np.all(err < 2e-3 * scale) and np.all(smooth < 1e-5 * scale)
    # without the feed-forward terms (tau_g', and the SvEA filter of tau_g'') it does not:
    # the coupled links' tau_g'' reaches the joint torque
    _, smooth_off, _ = _tracking_error(frictionless_arm, gravity_ff=False)
    assert np.all(smooth_off > 30 * smooth) and np.all(smooth_off > 1e-3)


@pytest.fixture(scope="module")
def main_run():
    st = load_setup("planar2_svea", "sim_svea_tc_df", "planar2_main")
    sim = st.simulation(observer=ObserverParams())
    return st, sim.run(st.scenario), sim


def test_the_arm_holds_its_pose_against_gravity_and_gives_way_to_the_push_as_K_p_says(main_run):
    st, r, sim = main_run
    hold = r.window(1.5, 2.0)
    np.testing.assert_allclose(r.q[hold], np.broadcast_to([0.5, 0.3], r.q[hold].shape), atol=2e-3)
    # the springs carry the links: tau_j = tau_g(q_d) (3) at rest
    tg = sim.gravity.tau_g(np.array([0.5, 0.3]))
    assert np.all(np.abs(tg) > 2.0)
    np.testing.assert_allclose(r.tau_j[hold].mean(axis=0), tg, rtol=2e-2)
    # under the 5 Nm push on joint_a the stiffness K_p of (6) gives way by 5 / K_p
    K_p = st.controller.impedance.K_p
    pushed = r.window(3.5, 4.0)
    assert r.q[pushed, 0].mean() - 0.5 == pytest.approx(5.0 / K_p[0], rel=0.05)
    assert abs(r.q[pushed, 1].mean() - 0.3) < 0.2 * 5.0 / K_p[1]


def test_joint_b_hits_its_end_stop_the_bounces_die_down_and_the_port_creates_no_energy(main_run):
    st, r, sim = main_run
    t_hit = st.scenario.last_step_time
    v = collision_verdict(r, t_hit, joint=1)
    assert v.stable and max(r.q[r.t > t_hit, 1]) > 0.6
    # joint_a holds through joint_b's collision
    assert np.max(np.abs(r.q[r.t > t_hit, 0] - 0.5)) < 0.05
    obs = sim.observer
    assert obs.events == 0
    # the largest excesses are the torque loop's own storage (the positive-real lemma's, which
    # G leaves out) in the two big steps, each below the observer's tolerance 0.02 J + 0.5 %
    # of what 1/2 K_p (q - q_d)^2 held at the step: joint_a's 0.5 rad lift against gravity
    # (12.5 J), joint_b's 0.6 rad step into its stop (18 J)
    assert obs.peak[0] < 0.02 + 0.005 * 12.5 and obs.peak[1] < 0.02 + 0.005 * 18.0


# -- what the per-joint checks predict on the coupled arm --------------------------------------

@pytest.fixture(scope="module")
def sea_arm(tmp_path_factory):
    """planar2 with SEA joints (D_j = 0, the SEA of Table II), and a short collision scenario:
    holding (0.5, 0.3), joint_b's q_d steps to 0.9 rad at 1 s, past its stop at 0.6 rad."""
    root = tmp_path_factory.mktemp("sea_arm")
    d = yaml.safe_load(resolve_config("planar2_svea", "systems").read_text())
    d["actuator"]["D_j"] = 0.0
    d["robot_description"] = str(resolve_config("planar2_svea", "systems").parent.parent / "robots" / "planar2.urdf")
    (root / "planar2_sea.yaml").write_text(yaml.safe_dump(d, sort_keys=False))
    (root / "collision.yaml").write_text(yaml.safe_dump(
        {"name": "planar2_collision", "duration": 5.0, "q0": [0.5, 0.3],
         "q_d": [{"t": 0.0, "value": [0.5, 0.3]}, {"t": 1.0, "value": [0.5, 0.9]}]}))
    return str(root / "planar2_sea.yaml"), str(root / "collision.yaml")


def _joint_b_check(st, M: float) -> float:
    from svea_control.core.sampled import Link, closed_loop_matrix, spectral_radius
    c, p = st.controller, st.system.plant
    link = Link(M=M, D_l=float(p["D_l"]), K_e=float(p["end_stop"]["stiffness"][1]), D_m=float(p["motor_viscous"]))
    return spectral_radius(closed_loop_matrix(st.system.actuator, c.impedance, c.torque, c.signal.rate_hz,
                                              c.signal.delay_samples, link, j=1, chain=c.signal))


def test_the_per_joint_sampled_check_with_the_joints_own_inertia_predicts_the_arms_collisions(main_run, sea_arm):
    """The sampled check (core/sampled.py, the signal chain of Fig. 11) models one decoupled
    joint.  Given joint_b's own inertia M_bb = I_2 + m_2 lc_2^2 = 0.125 kg m^2 (an entry of
    M(q) that does not depend on q: joint_a held) and its stop's spring, it gives all three
    verdicts of the coupled arm's collision: SvEA K_d 20 stable, SEA K_d 20 unstable, and
    SEA K_d 5 unstable -- which on the bench's 1 kg m^2 link it calls stable, as the
    simulator finds there.  With joint_a free instead, 1 / (M^-1)_bb, it misses SEA K_d 5."""
    sea_sys, collision = sea_arm
    st_svea, r_svea, _ = main_run
    verdicts = {"svea_kd20": (st_svea, collision_verdict(r_svea, st_svea.scenario.last_step_time, joint=1).stable)}
    for key, ctl in (("sea_kd20", "sim_sea_tc_df_kd20"), ("sea_kd5", "sim_sea_tc_df_kd5")):
        st = load_setup(sea_sys, ctl, collision)
        r = st.simulation().run(st.scenario)
        verdicts[key] = (st, collision_verdict(r, 1.0, joint=1).stable)
    assert {k: v for k, (_, v) in verdicts.items()} == {"svea_kd20": True, "sea_kd20": False, "sea_kd5": False}
    from svea_control.core.rigid_body import rigid_body_model
    links = rigid_body_model(st_svea.system.robot_description, st_svea.system.joint_names)
    Mq = links.mass_matrix(np.array([0.5, 0.6]))
    assert Mq[1, 1] == pytest.approx(0.125, rel=1e-6)
    for key, (st, stable) in verdicts.items():
        assert (_joint_b_check(st, Mq[1, 1]) < 1.0) == stable, key
    st_kd5 = verdicts["sea_kd5"][0]
    assert _joint_b_check(st_kd5, 1.0) < 1.0                                # the bench's link
    assert _joint_b_check(st_kd5, 1.0 / np.linalg.inv(Mq)[1, 1]) < 1.0     # joint_a free: misses it


def test_svea_sim_run_judges_and_plots_each_joint(tmp_path):
    from svea_sim.cli import main as sim_main
    import json
    out = tmp_path / "run.json"
    assert sim_main(["run", "--system", "planar2_svea", "--scenario", "planar2_main", "--duration", "7.5",
                     "--json", str(out), "--plot", str(tmp_path / "arm.png")]) == 0
    s = json.loads(out.read_text())
    assert set(s["joints"]) == {"joint_a", "joint_b"}
    assert s["stable_after_collision"] == all(j["stable_after_collision"] for j in s["joints"].values())
    # joint_b bounces on its stiff stop (under a mrad, each lower than the one before);
    # joint_a takes the reaction of link 2's swing through M(q) and gives way by ~10 mrad:
    # the highest first excursion, so the joint the top level reports
    a, b = s["joints"]["joint_a"], s["joints"]["joint_b"]
    assert len(b["bounce_peaks"]) >= 3 and b["bounce_peaks"][0] < 1e-3
    assert all(y <= x for x, y in zip(b["bounce_peaks"], b["bounce_peaks"][1:]))
    assert a["bounce_peaks"][0] > 5e-3
    assert s["judged_joint"] == "joint_a" and s["bounce_peaks"] == a["bounce_peaks"]
    for nm in ("joint_a", "joint_b"):
        assert (tmp_path / f"arm_{nm}.png").stat().st_size > 10_000


def test_lwr7_holds_its_pose_against_gravity_and_the_elbows_collision_dies_down():
    """The 7-joint arm (config/systems/lwr7.yaml): the lifted pose is held against gravity by
    every joint, and the elbow's bounces on its stop decay while the other joints hold."""
    st = with_overrides(load_setup("lwr7", "sim_svea_tc_df", "lwr7_main"), duration=8.5)
    sim = st.simulation(observer=ObserverParams())
    r = sim.run(st.scenario)
    q_d = np.array([0.0, -0.6, 0.0, -2.356, 0.0, 1.571, 0.785])
    hold = r.window(1.5, 2.0)
    np.testing.assert_allclose(r.q[hold], np.broadcast_to(q_d, r.q[hold].shape), atol=2e-3)
    tg = sim.gravity.tau_g(q_d)
    assert abs(tg[3]) > 10.0                        # the elbow carries the forearm and the wrist
    np.testing.assert_allclose(r.tau_j[hold].mean(axis=0), tg, atol=0.2)
    v = collision_verdict(r, 6.0, joint=3)
    assert v.stable and len(v.bounce_peaks) >= 3 and max(r.q[r.t > 6.0, 3]) > -2.0
    others = [j for j in range(7) if j != 3]
    assert np.max(np.abs(r.q[r.t > 6.0][:, others] - q_d[others])) < 0.1
    assert sim.observer.events == 0
