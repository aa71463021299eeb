"""svea from a lab's own node, written the ordinary way: default QoS everywhere
(``create_publisher(JointState, "/svea/q_d", 10)``), set-points stamped with
``get_clock().now()``, joint states read by name.

In every deployment (composed, split, separate; realtime, and lockstep on ``/clock``):
the link follows the client's q_d, and the stamps of ``joint_states`` are the node
clock's time.  On a 2-joint system a message naming the joints in another order goes
to the right joints, and one naming an unknown joint is refused, counted and named; on the
coupled two-link arm of a robot description the client moves both links against gravity.
Wall-clock runs assert only what holds with a busy core: the link reaches its target
within a generous time, stamps are near the clock (the median, not every message).
"""

from __future__ import annotations

import statistics
import threading
from pathlib import Path
from typing import Any

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from svea_sim.bringup import RunConfig, node_parameters

from graph_util import IMPEDANCE, IMPEDANCE_MODULE, PLANT, PLANT_MODULE, TORQUE_MODULE, controller_at_rate, \
    wait_for, write_params

RATE = 500.0
CONTROL_NODE = "svea_control.nodes.control_node"


class LabClient(Node):
    """A plain rclpy node as a lab writes one (nothing of svea imported)."""

    def __init__(self, context: Any, sim_time: bool = False) -> None:
        super().__init__("lab_client", context=context,
                         parameter_overrides=[Parameter("use_sim_time", value=sim_time)])
        self.pub = self.create_publisher(JointState, "/svea/q_d", 10)
        self.create_subscription(JointState, "/svea/joint_states", self.on_state, 10)
        self.lock = threading.Lock()
        self.q: dict[str, float] = {}
        self.offsets_ns: list[int] = []    # receive time (node clock) - stamp

    def on_state(self, msg: JointState) -> None:
        now = self.get_clock().now().nanoseconds
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        with self.lock:
            self.q = dict(zip(msg.name, msg.position))
            self.offsets_ns.append(now - stamp)

    def send(self, q_d: dict[str, float]) -> None:
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = list(q_d)
        msg.position = [float(v) for v in q_d.values()]
        self.pub.publish(msg)

    def position(self, joint: str) -> float | None:
        with self.lock:
            return self.q.get(joint)


@pytest.fixture
def client(ros, request):
    sim_time = getattr(request, "param", False)
    c = LabClient(ros.context, sim_time)
    ros.executor.add_node(c)
    yield c
    ros.executor.remove_node(c)
    c.destroy_node()


def start_stack(procs, tmp_path: Path, deployment: str, mode: str = "realtime", system: str = "table2_svea"):
    """The stack from the bring-up's params file, no scenario: the client is its only source of q_d."""
    cfg = RunConfig(mode=mode, rate_hz=RATE, system=system, controller=str(controller_at_rate(tmp_path, RATE)),
                    deployment=deployment, mcap=False, record=False, scenario_driver=False,
                    extra={"plant": {"watchdog_cycles": 500, "scenario_file": "", "duration": 0.0},
                           "impedance_controller": {"scenario_file": ""}})
    params = write_params(tmp_path / "params.yaml", node_parameters(cfg))
    args = ["--params-file", str(params)]
    if deployment == "separate":
        for name, module in (("torque_controller", TORQUE_MODULE), ("impedance_controller", IMPEDANCE_MODULE),
                             ("plant", PLANT_MODULE)):
            procs.start(name, module, args)
    else:
        procs.start("control_node", CONTROL_NODE, args)
        if deployment == "split":
            procs.start("impedance_controller", IMPEDANCE_MODULE, args)


def drive_and_follow(procs, ros, client: LabClient, joint: str = "joint1", target: float = -0.1) -> None:
    ros.wait_diag(PLANT, lambda d: int(d.get("answers", 0)) > 50, timeout=60.0, what="the loop closed")
    wait_for(lambda: client.pub.get_subscription_count() >= 1, 30.0, 0.05, "a q_d reader matched")
    wait_for(lambda: client.position(joint) is not None, 30.0, 0.05, "joint states by name")
    client.send({joint: target})
    wait_for(lambda: abs(client.position(joint) - target) < 0.01, 60.0, 0.05,
             f"{joint} at q_d = {target} (now {client.position(joint)})")
    assert all(p.alive() for p in procs.procs), procs.describe()
    d = ros.wait_diag(IMPEDANCE, lambda d: d.get("q_d_setpoints", 0) >= 1, timeout=10.0, what="the set-point counted")
    assert d.get("rejected_q_d", 0) == 0, d


@pytest.mark.parametrize("deployment", ["composed", "split", "separate"])
def test_a_default_qos_now_stamped_client_drives_the_link_in_realtime(procs, ros, client, tmp_path, deployment):
    start_stack(procs, tmp_path, deployment)
    drive_and_follow(procs, ros, client)
    with client.lock:
        off = list(client.offsets_ns)
    assert len(off) > 100
    # ROS time: the stamps are the clock's (plant time since start would be ~1.7e9 s off) ...
    assert statistics.median(off) < 20e6 and max(off) < 2e9, (statistics.median(off), max(off))
    # ... and never ahead of it (clock readings between processes: a millisecond of slack)
    assert min(off) > -1e6, min(off)
    codes = procs.stop()
    assert all(c == 0 for c in codes.values()), procs.describe()


@pytest.mark.parametrize("client", [True], indirect=True)
@pytest.mark.parametrize("deployment", ["composed", "separate"])
def test_a_sim_time_client_drives_the_link_in_lockstep(procs, ros, client, tmp_path, deployment):
    start_stack(procs, tmp_path, deployment, mode="lockstep")
    drive_and_follow(procs, ros, client)
    with client.lock:
        off = list(client.offsets_ns)
    # on /clock: the client's now() is the plant's time; every state is stamped at or just
    # before it (the newest /clock is the newest state)
    assert len(off) > 100 and statistics.median(off) < 20e6, statistics.median(off)
    codes = procs.stop()
    assert all(c == 0 for c in codes.values()), procs.describe()


def wait_for_both_joints(ros, client: LabClient) -> None:
    """The loop closed, the client's q_d matched, joint_a and joint_b read by name."""
    ros.wait_diag(PLANT, lambda d: int(d.get("answers", 0)) > 50, timeout=60.0, what="the loop closed")
    wait_for(lambda: client.pub.get_subscription_count() >= 1, 30.0, 0.05, "a q_d reader matched")
    wait_for(lambda: client.position("joint_a") is not None and client.position("joint_b") is not None, 30.0,
             0.05, "both joints by name")


def test_joints_are_matched_by_name_and_unknown_names_refused(procs, ros, client, tmp_path):
    start_stack(procs, tmp_path, "composed", system="two_joint_svea")
    wait_for_both_joints(ros, client)
    client.send({"joint_b": -0.15, "joint_a": -0.05})        # not the configured order
    wait_for(lambda: abs(client.position("joint_a") + 0.05) < 0.01 and abs(client.position("joint_b") + 0.15) < 0.01,
             60.0, 0.05, f"joint_a at -0.05 and joint_b at -0.15 (now {client.q})")
    client.send({"joint_a": -0.3, "elbow": -0.3})             # unknown joint: refused, nothing moves
    d = ros.wait_diag(IMPEDANCE, lambda d: d.get("rejected_q_d", 0) >= 1, timeout=20.0, what="the refusal counted")
    assert d["q_d_setpoints"] == 1, d
    client.send({"joint_a": -0.3})                            # a configured joint left out: refused too
    ros.wait_diag(IMPEDANCE, lambda d: d.get("rejected_q_d", 0) >= 2, timeout=20.0, what="the second refusal")
    assert abs(client.position("joint_a") + 0.05) < 0.01, client.q
    codes = procs.stop()
    assert codes == {"control_node": 0}, procs.describe()
    log = procs.procs[0].output()   # the warning names the joint (warnings are throttled to one a second)
    assert "q_d refused: name: unknown joint 'elbow' (configured: joint_a, joint_b)" in log, log[-3000:]


def test_a_default_qos_client_drives_the_coupled_arm_by_joint_name(procs, ros, client, tmp_path):
    # the two-link arm of a robot description (coupled links, gravity compensated): the same
    # client, names in its own order, moves both links against gravity and holds them there
    start_stack(procs, tmp_path, "composed", system="planar2_svea")
    wait_for_both_joints(ros, client)
    client.send({"joint_b": 0.3, "joint_a": 0.4})
    wait_for(lambda: abs(client.position("joint_a") - 0.4) < 0.01 and abs(client.position("joint_b") - 0.3) < 0.01,
             60.0, 0.05, f"joint_a at 0.4 and joint_b at 0.3 (now {client.q})")
    d = ros.wait_diag(IMPEDANCE, lambda d: d.get("q_d_setpoints", 0) >= 1, timeout=10.0, what="the set-point counted")
    assert d.get("rejected_q_d", 0) == 0, d
    codes = procs.stop()
    assert codes == {"control_node": 0}, procs.describe()
