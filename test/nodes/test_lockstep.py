"""The scenario through the ROS graph in lockstep reproduces the offline simulator.

``svea_sim.bringup.run`` starts the plant, torque and impedance nodes -- as separate
processes, or composed in ``control_node`` where the plant's cycle thread runs the
controllers' stages -- in lockstep mode (the plant and the impedance node read the
scenario file), records the cyclic topics and stops everything with SIGINT. The same
configuration through ``svea_sim.runner`` (the same core code) must give the same
trajectory: max |q_ros - q_sim| < 1e-9 rad.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import svea_sim.bringup as bringup
from svea_sim.bringup import RunConfig
from svea_sim.runner import load_setup

from graph_util import short_scenario

@pytest.fixture
def scenario_file(tmp_path: Path) -> Path:
    return short_scenario(tmp_path / "scenario.yaml")


@pytest.fixture
def raw_coverage(monkeypatch):
    """What the bring-up's observer received, before the summary fills gaps:
    the number of cycles without a sample, per recorded field."""
    seen: dict[str, int] = {}
    orig = bringup.to_result

    def spy(rec, *a, **kw):
        for f, v in rec.a.items():
            seen[f] = int(np.isnan(v).any(axis=1).sum())
        seen["cycles"] = rec.cycles
        return orig(rec, *a, **kw)
    monkeypatch.setattr(bringup, "to_result", spy)
    return seen


def run_both(tmp_path: Path, scenario: Path, system: str, controller: str, duration: float | None,
             deployment: str = "separate", extra: dict | None = None):
    out = tmp_path / "run"
    summary = bringup.run(RunConfig(mode="lockstep", rate_hz=3000.0, system=system, controller=controller,
                                    scenario=str(scenario), duration=duration, out=out, timeout=120.0,
                                    deployment=deployment, extra=extra or {}),
                          log=lambda *_: None)
    setup = load_setup(system, controller, str(scenario))
    scen = setup.scenario if duration is None else setup.scenario.with_duration(duration)
    sim = setup.simulation().run(scen)
    rec = dict(np.load(out / "recording.npz"))
    return summary, sim, rec, out


def check_reproduces(summary, sim, rec, raw_coverage, out: Path, cycles: int,
                     processes=("plant", "torque_controller", "impedance_controller", "recorder")) -> None:
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in sorted(out.glob("*.log")))
    assert summary["completed"], logs
    assert summary["clean_shutdown"], (summary["exit_codes"], logs)
    assert all(c == 0 for c in summary["exit_codes"].values()), summary["exit_codes"]
    assert set(summary["exit_codes"]) == set(processes)
    assert summary["recorded_cycles"] == cycles
    # every cycle arrived (the npz has gaps forward-filled, so coverage is checked on the raw record)
    assert raw_coverage["cycles"] == cycles
    missing = {f: n for f, n in raw_coverage.items() if f != "cycles" and n}
    assert not missing, f"cycles without a sample: {missing}"
    for f in ("q", "qdot", "theta", "tau_j", "tau_d", "tau_m", "q_d"):
        assert rec[f].shape == (cycles, 1), f
        assert np.all(np.isfinite(rec[f])), f

    assert sim.q.shape == (cycles, 1)
    dq = np.max(np.abs(rec["q"] - sim.q))
    assert dq < 1e-9, f"max |q_ros - q_sim| = {dq:.3g} rad"
    assert np.max(np.abs(rec["qdot"] - sim.qdot)) < 1e-9
    assert np.max(np.abs(rec["tau_d"] - sim.tau_d)) < 1e-9
    assert np.max(np.abs(rec["q_d"] - sim.q_d)) == 0.0
    # motor_states carries the torque applied over the previous period
    assert np.all(rec["tau_m"][0] == 0.0)
    dtm = np.max(np.abs(rec["tau_m"][1:] - sim.tau_m[:-1]))
    assert dtm < 1e-9, f"max |tau_m_ros[k] - tau_m_sim[k-1]| = {dtm:.3g} Nm"
    # the run is not trivial: the loop moved the link, the push and the end stop acted
    assert np.min(sim.q) < -0.1
    assert np.max(np.abs(sim.tau_m)) > 10.0


def check_sim_time(out: Path, cycles: int, rate: float = 3000.0) -> None:
    """use_sim_time: the recorder's log times and the nodes' diagnostics stamps are plant
    time from /clock (a wall-clock stamp would be ~1.8e18 ns), read back with rosbags."""
    from rosbags.highlevel import AnyReader

    end_ns = cycles * 1e9 / rate
    with AnyReader([out / "run"]) as r:   # the bag directory
        by = {c.topic: c for c in r.connections}
        states = [(log_ns, r.deserialize(raw, c.msgtype))
                  for c, log_ns, raw in r.messages(connections=[by["/svea/joint_states"]])]
        logs = [log_ns for log_ns, _ in states]
        diag = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=[by["/diagnostics"]])]
        clock = sum(1 for _ in r.messages(connections=[by["/clock"]]))
    # every state once; a state whose answer is slow is sent again while the plant waits
    # (every 50 ms), and the recorder keeps what was sent
    distinct = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in states}
    assert len(distinct) == cycles and clock > 0, (len(distinct), len(logs))
    # plant time as far as the recorder had seen it (it may lag its backlog, never by the wall clock)
    assert 0 <= min(logs) and max(logs) <= end_ns + 1e9, (min(logs), max(logs))
    assert max(logs) - min(logs) > 0.5 * end_ns, "log times do not follow /clock"
    stamps = [d.header.stamp.sec * 10**9 + d.header.stamp.nanosec for d in diag]
    assert stamps and all(0 <= t <= end_ns + 1e9 for t in stamps), stamps[:5]


def test_lockstep_svea_tc_df_reproduces_the_offline_simulator(domain, tmp_path, scenario_file, raw_coverage):
    summary, sim, rec, out = run_both(tmp_path, scenario_file, "table2_svea", "sim_svea_tc_df", None)
    check_reproduces(summary, sim, rec, raw_coverage, out, cycles=3600)
    check_sim_time(out, cycles=3600)


def test_lockstep_composed_reproduces_the_offline_simulator(domain, tmp_path, scenario_file, raw_coverage):
    # one process, one cycle: the plant's cycle thread runs both controllers' stages
    summary, sim, rec, out = run_both(tmp_path, scenario_file, "table2_svea", "sim_svea_tc_df", None, "composed")
    check_reproduces(summary, sim, rec, raw_coverage, out, cycles=3600, processes=("stack",))   # it records itself
    check_sim_time(out, cycles=3600)


def test_lockstep_sea_tc_df_reproduces_the_offline_simulator(domain, tmp_path, scenario_file, raw_coverage):
    # Fig. 12's K_d = 20: with the shipped chain the sampled guard refuses it (unstable on a
    # 1e4 N m/rad stop), so it runs as the paper's counter-example, with unsafe gains allowed
    unsafe = {"allow_unsafe_gains": True}
    summary, sim, rec, out = run_both(tmp_path, scenario_file, "table2_sea", "sim_sea_tc_df_kd20", None,
                                      extra={"torque_controller": unsafe, "impedance_controller": unsafe})
    check_reproduces(summary, sim, rec, raw_coverage, out, cycles=3600)


def test_summary_of_a_run_ending_shortly_after_the_last_step(scenario_file):
    # the exact call bringup.run() makes on its recording, here on the offline result (cheap)
    from svea_sim.metrics import collision_verdict

    setup = load_setup("table2_sea", "sim_sea_tc_df_kd20", str(scenario_file))
    scen = setup.scenario.with_duration(0.9)
    res = setup.simulation().run(scen)
    v = collision_verdict(res, scen.last_step_time)
    assert isinstance(v.stable, bool)


def test_lockstep_with_the_bench_model_reproduces_the_offline_simulator(domain, tmp_path, scenario_file,
                                                                       raw_coverage):
    """The bench model's seeded noise, delays, sensor dynamics, lag and Stribeck friction
    run in the plant node as offline: the same commands, cycle for cycle."""
    import yaml

    from svea_control.core.config import config_dir
    d = yaml.safe_load((config_dir() / "systems" / "table2_svea.yaml").read_text())
    d["robot_description"] = str(config_dir() / "robots" / "svea_bench.urdf")
    d["bench"] = {"seed": 3, "tau_j_noise": 0.05, "tau_j_noise_fc": 500.0, "tau_j_offset": 0.1,
                  "encoder_noise": 2e-6, "measurement_delay": 1, "actuation_delay": 1, "sensor_fn": 800.0,
                  "sensor_zeta": 0.5, "current_loop_tc": 2e-4, "motor_static": 14.0, "stribeck_velocity": 0.02}
    system = tmp_path / "table2_svea_bench.yaml"
    system.write_text(yaml.safe_dump(d))
    summary, sim, rec, out = run_both(tmp_path, scenario_file, str(system), "sim_svea_tc_df", None, "composed")
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in sorted(out.glob("*.log")))
    assert summary["completed"] and summary["clean_shutdown"], logs
    assert summary["recorded_cycles"] == 3600 and raw_coverage["cycles"] == 3600
    # joint_states carries what the bench's sensors read, the simulator logs the true state:
    # the commands computed from those readings must agree
    assert np.max(np.abs(rec["tau_d"] - sim.tau_d)) < 1e-9
    dtm = np.max(np.abs(rec["tau_m"][1:] - sim.tau_m[:-1]))
    assert dtm < 1e-9, f"max |tau_m_ros[k] - tau_m_sim[k-1]| = {dtm:.3g} Nm"
    assert np.std(rec["tau_j"][1:] - sim.tau_j[:-1]) > 0.02      # the noise is in the readings
    assert np.max(np.abs(sim.tau_m)) > 10.0


ARM_SCENARIO = """name: planar2_short
duration: 1.2
q0: [0.0, 0.0]
q_d:
  - {t: 0.0, value: [0.5, 0.3]}
  - {t: 0.6, value: [0.5, 0.9]}
tau_ext:
  - {start: 0.3, end: 0.5, value: [5.0, 0.0]}
"""


@pytest.mark.parametrize("deployment", ["composed", "separate"])
def test_lockstep_arm_reproduces_the_offline_simulator(domain, tmp_path, raw_coverage, deployment):
    """The coupled two-link arm (M(q) from its URDF, gravity compensated): lift against
    gravity, a push on joint_a, joint_b into its stop; the ROS graph, in one process or in
    three, gives the offline simulator's trajectory on both joints, named as the
    description names them."""
    scenario = tmp_path / "arm.yaml"
    scenario.write_text(ARM_SCENARIO)
    summary, sim, rec, out = run_both(tmp_path, scenario, "planar2_svea", "sim_svea_tc_df", None, deployment)
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in sorted(out.glob("*.log")))
    assert summary["completed"] and summary["clean_shutdown"], logs
    assert summary["recorded_cycles"] == raw_coverage["cycles"] == 3600
    assert not {f: n for f, n in raw_coverage.items() if f != "cycles" and n}
    for f in ("q", "qdot", "tau_d"):
        assert rec[f].shape == (3600, 2), f
        d = np.max(np.abs(rec[f] - getattr(sim, f)))
        assert d < 1e-9, f"max |{f}_ros - {f}_sim| = {d:.3g}"
    assert np.max(np.abs(rec["tau_m"][1:] - sim.tau_m[:-1])) < 1e-9
    # the run is not trivial: both links lifted against gravity, joint_b reached its stop
    assert np.min(sim.q[-1]) > 0.25 and np.max(sim.q[:, 1]) > 0.6
    from rosbags.highlevel import AnyReader
    with AnyReader([out / "run"]) as r:
        c = next(c for c in r.connections if c.topic == "/svea/joint_states")
        _, _, raw = next(iter(r.messages(connections=[c])))
        assert list(r.deserialize(raw, c.msgtype).name) == ["joint_a", "joint_b"]
    # svea-analyze reads the arm's recording per joint, with the port's tau_g taken off
    from svea_sim.analysis.report import analyze
    from svea_sim.analysis.run import load_run
    from svea_sim.metrics import collision_verdict
    run = load_run(out / "run")
    res = analyze(run)
    assert set(res["joints"]) == {"joint_a", "joint_b"}
    from svea_sim.analysis.report import plots
    files = plots(run, res, tmp_path / "analysis")
    assert {p.name for p in files} >= {"scenario_joint_a.png", "scenario_joint_b.png"}
    for j, nm in enumerate(("joint_a", "joint_b")):
        v = collision_verdict(sim, 0.6, j)
        got = res["joints"][nm]["collision"]
        assert got["stable"] == v.stable
        np.testing.assert_allclose(got["bounce_peaks_rad"], v.bounce_peaks[:10], atol=1e-9)
    assert res["collision"]["stable"] == all(res["joints"][nm]["collision"]["stable"] for nm in res["joints"])
    assert res["energy"]["passive"], res["energy"]


def test_lockstep_composed_lwr7_reproduces_the_offline_simulator(domain, tmp_path, raw_coverage):
    """The 7-joint arm, half a second of its main scenario (the lift against gravity): the
    graph gives the offline simulator's seven trajectories, under the description's names."""
    from svea_control.core.config import resolve_config
    summary, sim, rec, out = run_both(tmp_path, resolve_config("lwr7_main", "scenarios"), "lwr7", "sim_svea_tc_df",
                                      0.5, "composed")
    assert summary["completed"] and summary["clean_shutdown"]
    assert summary["recorded_cycles"] == raw_coverage["cycles"] == 1500
    assert rec["q"].shape == (1500, 7)
    for f in ("q", "qdot", "tau_d"):
        assert np.max(np.abs(rec[f] - getattr(sim, f))) < 1e-9, f
    assert np.max(np.abs(sim.q[-1] - sim.q[0])) > 0.05      # it moved
