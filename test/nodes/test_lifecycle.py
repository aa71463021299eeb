"""The joint and controller nodes as managed (lifecycle) nodes, driven from another
process through ``~/change_state`` / ``~/get_state`` (what ``ros2 lifecycle set`` calls).

A plant with ``autostart: false`` does not cycle until activated; deactivating it is
safe torque off (zero motor torque while the plant time runs on), activating it again
resumes the loop; ``~/enable`` is refused while it is not active.
"""

from __future__ import annotations

import time

import pytest
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from svea_control.tools.lifecycle_manager import LifecycleError, LifecycleManager
from svea_msgs_py import qos
from svea_sim.bringup import RunConfig, node_parameters

from graph_util import (IMPEDANCE, IMPEDANCE_MODULE, PLANT, PLANT_MODULE, TORQUE, TORQUE_MODULE, controller_at_rate,
                        wait_for, write_params)

RATE = 500.0


def trigger(ros, srv: str) -> Trigger.Response:
    cli = ros.node.create_client(Trigger, srv)
    assert cli.wait_for_service(timeout_sec=20.0), srv
    return ros.result(cli.call_async(Trigger.Request()))


@pytest.fixture
def managed_plant(procs, ros, tmp_path):
    cfg = RunConfig(mode="realtime", rate_hz=RATE, controller=str(controller_at_rate(tmp_path, RATE)), mcap=False,
                    record=False, scenario_driver=False, deployment="separate",
                    extra={"impedance_controller": {"q_d": [-0.2]}, "plant": {"watchdog_cycles": 250}})
    params = node_parameters(cfg)
    params["/svea/plant"]["ros__parameters"]["autostart"] = False
    params["/svea/plant"]["ros__parameters"]["min_subscribers"] = 0
    path = write_params(tmp_path / "params.yaml", params)
    args = ["--params-file", str(path)]
    motor = ros.collect(JointState, "motor_states", qos.RECORD)
    for name, module in (("torque_controller", TORQUE_MODULE), ("impedance_controller", IMPEDANCE_MODULE),
                         ("plant", PLANT_MODULE)):
        procs.start(name, module, args)
    mgr = LifecycleManager(ros.node, [PLANT, TORQUE, IMPEDANCE])
    mgr.wait(timeout=30.0)
    return mgr, motor


def efforts_after(ros, motor: list, t0: float) -> list[float]:
    return [float(m.effort[0]) for t, m in ros.snapshot(motor) if t > t0]


def test_a_managed_plant_cycles_only_while_active_and_deactivate_is_zero_torque(ros, procs, managed_plant):
    mgr, motor = managed_plant
    assert mgr.state(PLANT) == "unconfigured"
    assert mgr.state(TORQUE) == "active" and mgr.state(IMPEDANCE) == "active"   # autostart
    time.sleep(1.0)
    assert not ros.snapshot(motor), "the plant published before it was activated"
    res = trigger(ros, f"{PLANT}/enable")
    assert not res.success and "unconfigured" in res.message, res.message

    mgr.bring_up([PLANT])
    assert mgr.state(PLANT) == "active"
    # the loop runs: holding q_d = -0.2 away from rest needs a clearly non-zero torque
    wait_for(lambda: len(ros.snapshot(motor)) > 200 and abs(efforts_after(ros, motor, 0.0)[-1]) > 1.0, 20.0,
             what="the loop to hold q_d with torque")

    mgr.change(PLANT, "deactivate")
    t_off = time.monotonic()
    n0 = len(ros.snapshot(motor))
    wait_for(lambda: len(efforts_after(ros, motor, t_off)) > 100, 20.0, what="states after deactivate")
    off = efforts_after(ros, motor, t_off)[5:]   # the first few left before the transition landed
    assert off and all(e == 0.0 for e in off), off[:10]
    assert len(ros.snapshot(motor)) > n0, "the plant time stopped: deactivate is torque off, not a freeze"
    res = trigger(ros, f"{PLANT}/enable")
    assert not res.success and "inactive" in res.message, res.message

    mgr.change(PLANT, "activate")
    t_on = time.monotonic()
    wait_for(lambda: any(abs(e) > 1.0 for e in efforts_after(ros, motor, t_on)), 20.0, what="torque again")

    mgr.change(PLANT, "deactivate")
    mgr.change(PLANT, "cleanup")
    assert mgr.state(PLANT) == "unconfigured"
    time.sleep(0.3)
    n1 = len(ros.snapshot(motor))
    time.sleep(1.0)
    assert len(ros.snapshot(motor)) == n1, "the cycle still runs after cleanup"
    codes = procs.stop()
    assert all(c == 0 for c in codes.values()), procs.describe()


def test_a_controller_refuses_enable_until_activated_and_survives_a_wrong_transition(ros, procs, tmp_path):
    cfg = RunConfig(mode="realtime", rate_hz=RATE, controller=str(controller_at_rate(tmp_path, RATE)), mcap=False,
                    record=False, scenario_driver=False, deployment="separate")
    params = node_parameters(cfg, managed=True)
    path = write_params(tmp_path / "params.yaml", params)
    procs.start("torque_controller", TORQUE_MODULE, ["--params-file", str(path)])
    mgr = LifecycleManager(ros.node, [TORQUE])
    mgr.wait(timeout=30.0)
    assert mgr.state(TORQUE) == "unconfigured"
    res = trigger(ros, f"{TORQUE}/enable")
    assert not res.success and "unconfigured" in res.message, res.message
    with pytest.raises(LifecycleError, match="activate refused"):
        mgr.change(TORQUE, "activate")          # not a transition from unconfigured: refused, node alive
    mgr.bring_up([TORQUE])
    assert mgr.state(TORQUE) == "active"
    d = ros.wait_diag(TORQUE, lambda d: d.get("lifecycle") == "active", timeout=10.0)
    assert d["enabled"] is True
    res = trigger(ros, f"{TORQUE}/enable")
    assert res.success, res.message
