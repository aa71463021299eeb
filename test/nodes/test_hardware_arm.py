"""An arm on one CAN bus through the ROS graph, deterministic: the hardware node drives the
coupled two-link arm's joints at node IDs 1 and 2 (``dlr_arm``: one broadcast sync, each
joint's own frames) against the virtual arm on python-can's virtual bus, both controllers
in its cycle, in lockstep.  The run follows the offline simulator of the same arm to the
resolution of the CAN frames on both joints (each starting at its own q0), and reports each
joint's counters."""

from __future__ import annotations

import numpy as np

import svea_sim.bringup as bringup
from svea_sim.bringup import RunConfig
from svea_sim.runner import load_setup

ARM_SCENARIO = """name: planar2_can
duration: 0.8
q0: [0.2, -0.1]
q_d:
  - {t: 0.0, value: [0.5, 0.3]}
tau_ext:
  - {start: 0.3, end: 0.5, value: [5.0, 0.0]}
"""


def test_arm_over_can_in_lockstep_follows_the_simulator_on_every_joint(domain, tmp_path):
    scenario = tmp_path / "arm.yaml"
    scenario.write_text(ARM_SCENARIO)
    out = tmp_path / "run"
    s = bringup.run(RunConfig(mode="lockstep", rate_hz=3000.0, system="planar2_svea", controller="sim_svea_tc_df",
                              scenario=str(scenario), out=out, hardware=True, can_profile="dlr_arm",
                              deployment="composed", timeout=180.0,
                              extra={"hardware": {"lockstep_timeout": 10.0}}), log=lambda *_: None)
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in sorted(out.glob("*.log")))
    assert s["completed"] and s["clean_shutdown"], (s["exit_codes"], s.get("hardware_enable"), logs)
    assert s["hardware_enable"]["success"], s["hardware_enable"]
    hw = s["nodes"]["/svea/hardware"]
    for j in ("joint_a", "joint_b"):
        assert hw[f"{j}.can_incomplete_cycles"] == 0 and hw[f"{j}.faults"] == 0, hw
        assert hw[f"{j}.sent_on_answer"] >= 2400, hw
    assert s["recorded_cycles"] == 2400
    rec = dict(np.load(out / "recording.npz"))
    setup = load_setup("planar2_svea", "sim_svea_tc_df", str(scenario))
    sim = setup.simulation().run(setup.scenario)
    assert rec["q"].shape == (2400, 2)
    # the frames carry q and tau_j at 0.1 arcsec and 0.1 mNm: the loop sees those, the
    # simulator the exact values; both joints agree to far below their motion
    dq = np.max(np.abs(rec["q"] - sim.q), axis=0)
    assert np.all(dq < 2e-5), f"max |q_can - q_sim| per joint = {dq}"
    assert np.min(sim.q[-1]) > 0.2                  # both links lifted against gravity
    from rosbags.highlevel import AnyReader
    with AnyReader([out / "run"]) as r:
        c = next(c for c in r.connections if c.topic == "/svea/joint_states")
        _, _, raw = next(iter(r.messages(connections=[c])))
        assert list(r.deserialize(raw, c.msgtype).name) == ["joint_a", "joint_b"]


def _arm_params(tmp_path, hardware: dict) -> str:
    import yaml
    params = {"/**/control_node": {"ros__parameters": {"joint": "can", "impedance": "in_process"}},
              "/**/hardware": {"ros__parameters": {"interface": "socketcan", "channel": "can0",
                                                   "system_file": "planar2_svea", "rate_hz": 250.0, **hardware}},
              "/**/torque_controller": {"ros__parameters": {"system_file": "planar2_svea",
                                                            "controller_file": "sim_svea_tc_df_500hz"}},
              "/**/impedance_controller": {"ros__parameters": {"system_file": "planar2_svea",
                                                               "controller_file": "sim_svea_tc_df_500hz",
                                                               "q_d": [0.0, 0.0]}}}
    f = tmp_path / "arm_params.yaml"
    f.write_text(yaml.safe_dump(params))
    return str(f)


def test_joint_types_and_node_ids_of_an_arm_are_checked_before_the_bus_opens(procs, repo_root, tmp_path):
    # a second joint type: dlr_arm's frames with a finer torque scale (a smaller module)
    wrist = (repo_root / "config" / "can" / "dlr_arm.yaml").read_text().replace("name: dlr_arm", "name: dlr_arm_wrist")
    wrist = wrist.replace("tau_m:   {start: 0, type: int32, scale: 1.0e-4",
                          "tau_m:   {start: 0, type: int32, scale: 1.0e-5")
    assert "scale: 1.0e-5" in wrist
    (tmp_path / "dlr_arm_wrist.yaml").write_text(wrist)
    mixed = {"profile_files": ["dlr_arm", str(tmp_path / "dlr_arm_wrist.yaml")], "node_ids": [1, 2]}
    p = procs.start("arm_ok", "svea_control.nodes.control_node", ["--params-file", _arm_params(tmp_path, mixed)])
    assert p.wait(60.0) == 2, p.output()[-3000:]
    out = p.output()
    assert "cannot open CAN socketcan:can0" in out and "cannot run at" not in out, out[-3000:]
    # dlr_bench at consecutive node IDs: its state frames collide, and the node names both joints
    p = procs.start("arm_collide", "svea_control.nodes.control_node",
                    ["--params-file", _arm_params(tmp_path, {"profile_file": "dlr_bench", "node_ids": [1, 2]})])
    assert p.wait(60.0) == 2, p.output()[-3000:]
    out = p.output()
    assert "joint_b (node 2): frame motor_state has ID 0x182, which is joint_a's frame link_state" in out, out[-3000:]
    assert "cannot open CAN" not in out
    p = procs.start("arm_ids", "svea_control.nodes.control_node",
                    ["--params-file", _arm_params(tmp_path, {"profile_file": "dlr_arm", "node_ids": [3, 3]})])
    assert p.wait(60.0) == 2, p.output()[-3000:]
    assert "node_ids: each joint needs its own node ID, got [3, 3]" in p.output(), p.output()[-3000:]


def test_one_silent_joint_stops_the_arm_and_diagnostics_name_it(domain, procs, ros, tmp_path):
    """Realtime, through the graph: the two-link arm on dlr_arm at 250 Hz (hardware node,
    both controllers and the virtual arm in one process); joint_b falls silent (fault
    injection on it only), the arm stops with zero torque, /diagnostics names joint_b and
    counts its missing states; once it answers again ``~/enable`` brings the arm back."""
    from graph_util import NO_SAMPLED_GUARD, controller_at_rate, write_params
    from std_srvs.srv import Trigger
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from svea_sim.bringup import NODE_MODULES, node_parameters

    cfg = RunConfig(mode="realtime", rate_hz=250.0, system="planar2_svea", scenario="planar2_main",
                    controller=str(controller_at_rate(tmp_path, 250.0)), hardware=True, can_profile="dlr_arm",
                    deployment="composed", mcap=False, scenario_driver=False,
                    extra={"hardware": {"silent_cycles": 25, "min_subscribers": 0},
                           "virtual_joint": {"fault_joints": ["joint_b"]},
                           "torque_controller": NO_SAMPLED_GUARD, "impedance_controller": NO_SAMPLED_GUARD})
    params = write_params(tmp_path / "params.yaml", node_parameters(cfg))
    procs.start("stack", NODE_MODULES["hardware"], ["--params-file", str(params)], ["--composed"])
    HW = "/svea/hardware"

    def call(srv: str):
        c = ros.node.create_client(Trigger, srv)
        assert c.wait_for_service(timeout_sec=30.0), srv
        return ros.result(c.call_async(Trigger.Request()), 30.0)

    def set_param(name: str, value) -> None:
        c = ros.node.create_client(SetParameters, "/svea/virtual_joint/set_parameters")
        assert c.wait_for_service(timeout_sec=30.0)
        req = SetParameters.Request()
        req.parameters = [Parameter(name, value=value).to_parameter_msg()]
        assert ros.result(c.call_async(req), 10.0).results[0].successful

    ros.wait_diag(HW, lambda d: d.get("published", 0) > 50, timeout=60.0)
    res = call(f"{HW}/enable")
    assert res.success, res.message
    ros.wait_diag(HW, lambda d: d.get("enabled") is True, timeout=10.0)
    set_param("silent", True)
    d = ros.wait_diag(HW, lambda d: str(d.get("fault", "")).startswith("joint_b: joint silent"), timeout=15.0)
    assert d["enabled"] is False and d["safe_torque_off"] is True
    assert d["joint_b.can_incomplete_cycles"] > 0 and d["joint_a.faults"] == 1 and d["joint_b.faults"] == 1
    set_param("silent", False)
    res = call(f"{HW}/enable")
    assert res.success, res.message
    d = ros.wait_diag(HW, lambda d: d.get("enabled") is True and not d.get("fault"), timeout=10.0)
    codes = procs.stop()
    assert all(c == 0 for c in codes.values()), (codes, procs.describe())
