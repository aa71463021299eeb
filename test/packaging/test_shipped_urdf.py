"""The shipped robot descriptions (config/robots/) against the system files and the
controllers file, read with yourdfpy and lxml -- parsers independent of svea's own
(svea_control.core.robot_description, whose unit tests are in test/control/core/)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
import yourdfpy
from lxml import etree

from svea_control.core.config import load_system
from svea_control.core.robot_description import load_urdf
from svea_msgs_py import topics

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "config" / "robots"
SYSTEMS = sorted((ROOT / "config" / "systems").glob("*.yaml"))
CONTROLLERS = ROOT / "config" / "ros2_control" / "svea_controllers.yaml"
VARIANT = ROBOTS / "svea_bench_ros2_control.urdf"


def load(path: Path) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)


def described_systems() -> list[Path]:
    return [p for p in SYSTEMS if "robot_description" in yaml.safe_load(p.read_text())]


def transform_to_root(u: yourdfpy.URDF, link: str) -> np.ndarray:
    """The pose of ``link`` in the root frame at q = 0, from the joint origins."""
    parent_joint = {j.child: j for j in u.robot.joints}
    t = np.eye(4)
    while link in parent_joint:
        j = parent_joint[link]
        t = (j.origin if j.origin is not None else np.eye(4)) @ t
        link = j.parent
    return t


def axis_inertia(u: yourdfpy.URDF, joint: yourdfpy.Joint) -> float:
    """The child link's moment of inertia about the joint axis (through the joint origin)."""
    inertial = u.link_map[joint.child].inertial
    pose = inertial.origin if inertial.origin is not None else np.eye(4)
    rot, com = pose[:3, :3], pose[:3, 3]
    a = np.asarray(joint.axis, dtype=float) / np.linalg.norm(joint.axis)
    about_com = a @ rot @ inertial.inertia @ rot.T @ a
    lever = com - (com @ a) * a
    return float(about_com + inertial.mass * (lever @ lever))


def test_every_shipped_description_is_valid_urdf():
    files = sorted(ROBOTS.glob("*.urdf"))
    assert {f.name for f in files} >= {"svea_bench.urdf", "svea_bench_ros2_control.urdf"}
    for f in files:
        u = load(f)
        assert u.validate(), f.name
        # yourdfpy and svea's parser agree on the joints svea names and on their limits
        ours = load_urdf(f)
        assert tuple(u.actuated_joint_names) == ours.joint_names, f.name
        for j in u.robot.joints:
            mine = ours.joint(j.name)
            assert (j.type, j.parent, j.child) == (mine.type, mine.parent, mine.child)
            if j.limit is not None and j.type != "fixed":
                assert (j.limit.lower, j.limit.upper, j.limit.effort, j.limit.velocity) == \
                    (mine.limit.lower, mine.limit.upper, mine.limit.effort, mine.limit.velocity)


def test_both_table2_systems_use_the_bench_description():
    named = {p.stem: yaml.safe_load(p.read_text())["robot_description"] for p in described_systems()}
    assert named.get("table2_svea") == named.get("table2_sea") == "svea_bench"


@pytest.mark.parametrize("system_file", described_systems(), ids=lambda p: p.stem)
def test_description_agrees_with_the_system_file(system_file):
    system = load_system(system_file)
    u = load(system.robot_description)
    assert tuple(u.actuated_joint_names) == system.joint_names
    joints = {j.name: j for j in u.robot.joints}
    stop = system.plant.get("end_stop", {})
    for i, name in enumerate(system.joint_names):
        j = joints[name]
        assert j.type == "revolute"
        # effort: the motor saturation of the system file
        assert j.limit.effort == pytest.approx(float(system.actuator.tau_m_max[i]))
        # the end stop is the end of free motion on its side (a joint of an arm may have none)
        pos = stop["position"][i] if isinstance(stop.get("position"), list) else stop.get("position")
        k = stop["stiffness"][i] if isinstance(stop.get("stiffness"), list) else stop.get("stiffness", 0.0)
        if k > 0.0:
            if stop.get("side", "upper") == "upper":
                assert j.limit.upper == pytest.approx(pos)
                assert j.limit.lower < pos
            else:
                assert j.limit.lower == pytest.approx(pos)
                assert j.limit.upper > pos
        assert 0.0 < j.limit.velocity < math.inf
        # decoupled joints: the link's inertia about the joint axis is the plant's M (coupled
        # links take theirs from the description itself); the link damping is D_l
        if system.plant.get("link_dynamics", "decoupled") == "decoupled":
            m = system.plant["M"]
            assert axis_inertia(u, j) == pytest.approx(m[i] if isinstance(m, list) else m, rel=1e-9)
        d_l = system.plant.get("D_l", 0.0)
        assert float(j.dynamics.damping) == pytest.approx(d_l[i] if isinstance(d_l, list) else d_l)
        # gravity model none: the joint axis is vertical in the root frame (horizontal motion)
        if system.gravity.model == "none":
            axis_root = transform_to_root(u, j.child)[:3, :3] @ (np.asarray(j.axis) / np.linalg.norm(j.axis))
            assert abs(abs(axis_root[2]) - 1.0) < 1e-12, axis_root
        # a physical inertia: positive definite, triangle inequality
        inertial = u.link_map[j.child].inertial
        ev = np.linalg.eigvalsh(inertial.inertia)
        assert inertial.mass > 0 and ev.min() > 0 and 2 * ev.max() <= ev.sum() + 1e-12


def canonical_without_ros2_control(path: Path) -> str:
    tree = etree.parse(str(path), etree.XMLParser(remove_comments=True, remove_blank_text=True))
    for el in tree.getroot().findall("ros2_control"):
        tree.getroot().remove(el)
    return etree.tostring(tree, method="c14n").decode()


def test_the_ros2_control_variant_is_the_bench_plus_the_tag():
    assert canonical_without_ros2_control(VARIANT) == canonical_without_ros2_control(ROBOTS / "svea_bench.urdf")
    assert etree.parse(str(ROBOTS / "svea_bench.urdf")).getroot().find("ros2_control") is None


def tag() -> etree._Element:
    tags = etree.parse(str(VARIANT)).getroot().findall("ros2_control")
    assert len(tags) == 1
    return tags[0]


def test_the_tag_configures_the_topic_bridge_onto_svea_topics():
    t = tag()
    assert t.get("type") == "system"
    assert t.findtext("hardware/plugin").strip() == "topic_based_ros2_control/TopicBasedSystem"
    params = {p.get("name"): p.text.strip() for p in t.findall("hardware/param")}
    assert params["joint_commands_topic"] == topics.fqn(topics.Q_D)
    assert params["joint_states_topic"] == topics.fqn(topics.JOINT_STATES)
    assert float(params["trigger_joint_command_threshold"]) >= 0.0
    names = [j.get("name") for j in t.findall("joint")]
    assert names == list(load(VARIANT).actuated_joint_names)
    for j in t.findall("joint"):
        assert [c.get("name") for c in j.findall("command_interface")] == ["position"]
        assert [s.get("name") for s in j.findall("state_interface")] == ["position", "velocity", "effort"]
        # no initial_value: the bridge's unset command is then 0.0 (PickNik) or NaN (ros-controls)
        assert j.find(".//param[@name='initial_value']") is None


def controllers() -> dict:
    return yaml.safe_load(CONTROLLERS.read_text())


def test_controllers_file_matches_the_tag():
    c = controllers()
    assert all(k.startswith("/**/") for k in c), list(c)     # any namespace
    cm = c["/**/controller_manager"]["ros__parameters"]
    assert isinstance(cm["update_rate"], int) and 100 <= cm["update_rate"] <= 1000
    assert cm["joint_state_broadcaster"]["type"] == "joint_state_broadcaster/JointStateBroadcaster"
    assert cm["joint_trajectory_controller"]["type"] == "joint_trajectory_controller/JointTrajectoryController"
    # JSB on its own topic: <ns>/joint_states is svea's state topic, the bridge's input
    assert c["/**/joint_state_broadcaster"]["ros__parameters"]["use_local_topics"] is True
    jtc = c["/**/joint_trajectory_controller"]["ros__parameters"]
    t = tag()
    tag_joints = {j.get("name"): j for j in t.findall("joint")}
    assert jtc["joints"] == list(tag_joints)
    for name in jtc["joints"]:
        cmd = [x.get("name") for x in tag_joints[name].findall("command_interface")]
        state = [x.get("name") for x in tag_joints[name].findall("state_interface")]
        assert set(jtc["command_interfaces"]) <= set(cmd)
        assert set(jtc["state_interfaces"]) <= set(state)
    assert jtc["command_interfaces"] == ["position"] and jtc["state_interfaces"] == ["position", "velocity"]
    # start from the measured q on activation, never from the bridge's unset command
    assert jtc["set_last_command_interface_value_as_state_on_activation"] is False
    cons = jtc["constraints"]
    assert cons["goal_time"] > 0 and cons["stopped_velocity_tolerance"] > 0
    for name in jtc["joints"]:
        assert 0 < cons[name]["goal"] < cons[name]["trajectory"]


def test_update_rate_steps_stay_small_at_the_velocity_limit():
    """The rate's justification in the file: one set-point step at the URDF's velocity
    limit stays below 5 mrad (0.5 Nm of tau_d at K_p = 100 Nm/rad)."""
    rate = controllers()["/**/controller_manager"]["ros__parameters"]["update_rate"]
    v = load(VARIANT).robot.joints[0].limit.velocity
    assert v / rate < 5e-3
