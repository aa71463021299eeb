"""NaN and out-of-range messages are refused and counted, never propagated into a command.

The test process plays the plant (for the controllers) or the controllers (for the
plant): it publishes hand-made messages and watches what the node answers and what
its /diagnostics counters say (published at 1 Hz).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from svea_msgs_py import qos
from svea_msgs_py.convert import joint_state, stamp_to_ns
from svea_sim.scenario import cycle_stamp_ns

from graph_util import IMPEDANCE, IMPEDANCE_MODULE, PLANT, PLANT_MODULE, TORQUE, TORQUE_MODULE, get_values, wait_for

RATE = 3000.0            # the rate of the default controller file (sim_svea_tc_df)
NAMES = ["joint1"]
NAN = float("nan")


def stamp(k: int) -> int:
    return cycle_stamp_ns(k, RATE)


def stamps_of(ros, lst: list) -> list[int]:
    return [stamp_to_ns(m.header.stamp) for _, m in ros.snapshot(lst)]


def link(k: int, q=0.0, qdot=0.0, tau_j=0.0) -> JointState:
    return joint_state(NAMES, stamp(k), np.atleast_1d(q), np.atleast_1d(qdot), np.atleast_1d(tau_j))


def desired(k: int, tau_d=0.0, tau_d_dot=0.0, q_d=0.0) -> JointState:
    # tau_d message layout: effort tau_d, velocity d(tau_d)/dt, position q_d
    return joint_state(NAMES, stamp(k), np.atleast_1d(q_d), np.atleast_1d(tau_d_dot), np.atleast_1d(tau_d))


class Counter:
    """A diagnostics counter of one node, read before and after an event."""

    def __init__(self, ros, node: str, key: str) -> None:
        self.ros, self.node, self.key = ros, node, key
        self.before = int(ros.next_diag(node)[key])

    def wait_increase(self, by: int = 1, timeout: float = 6.0) -> int:
        """Wait until the counter rose by ``by``; return by how much it rose."""
        d = self.ros.wait_diag(self.node, lambda d: int(d[self.key]) >= self.before + by, timeout,
                               f"{self.node} {self.key} to reach {self.before + by}")
        v = int(d[self.key])
        delta, self.before = v - self.before, v
        return delta


def assert_no_answer(ros, answers: list, k: int, wait: float = 0.3) -> None:
    time.sleep(wait)
    assert stamp(k) not in stamps_of(ros, answers), f"answered the refused message of cycle {k}"


def wait_answer(ros, answers: list, k: int, timeout: float = 5.0) -> JointState:
    def find():
        for _, m in ros.snapshot(answers):
            if stamp_to_ns(m.header.stamp) == stamp(k):
                return m
        return None
    return wait_for(find, timeout, 0.01, f"an answer stamped with cycle {k}")


@pytest.fixture
def controllers(procs, ros):
    """Torque and impedance nodes (no plant); the test publishes joint_states."""
    cmds = ros.collect(JointState, "motor_torque_cmd", qos.RECORD)
    tau_d = ros.collect(JointState, "tau_d", qos.RECORD)
    pub = ros.publisher(JointState, "joint_states", qos.CONTROL_PUB)
    procs.start("torque_controller", TORQUE_MODULE)
    procs.start("impedance_controller", IMPEDANCE_MODULE)
    try:
        wait_for(lambda: pub.get_subscription_count() >= 2, 30.0, 0.05, "both controllers to subscribe")
        ros.wait_diag(TORQUE, lambda d: True, 20.0)
        ros.wait_diag(IMPEDANCE, lambda d: True, 20.0)
    except BaseException:
        print(procs.describe())
        raise
    return pub, cmds, tau_d


def test_malformed_joint_states_are_refused_and_counted(ros, controllers, procs):
    pub, cmds, tau_d = controllers
    # a valid state is answered by both nodes, stamp echoed (the loop works)
    pub.publish(link(10, q=-0.05))
    c = wait_answer(ros, cmds, 10)
    assert np.all(np.isfinite(c.effort)) and len(c.effort) == 1
    wait_answer(ros, tau_d, 10)

    torque_rej = Counter(ros, TORQUE, "rejected_state")
    imp_rej = Counter(ros, IMPEDANCE, "rejected_state")
    bad = [
        link(20, q=NAN),                                              # NaN position
        link(30, qdot=float("inf")),                                  # inf velocity
        link(40, tau_j=NAN),                                          # NaN joint torque
        joint_state(NAMES, stamp(50), np.array([0.0, 0.0]), np.zeros(1), np.zeros(1)),   # 2 positions
        joint_state(NAMES, stamp(60), np.zeros(1), np.zeros(1), None),                   # no effort
        joint_state(NAMES, stamp(70)),                                                   # empty
    ]
    for i, msg in enumerate(bad, 1):
        k = 10 + 10 * i
        pub.publish(msg)
        time.sleep(0.3)   # the readers keep one sample: one at a time
        assert_no_answer(ros, cmds, k, wait=0.0)
        assert_no_answer(ros, tau_d, k, wait=0.0)
    assert torque_rej.wait_increase(len(bad)) == len(bad)
    assert imp_rej.wait_increase(len(bad)) == len(bad)
    time.sleep(0.2)
    for k in (20, 30, 40, 50, 60, 70):
        assert stamp(k) not in stamps_of(ros, cmds), k
        assert stamp(k) not in stamps_of(ros, tau_d), k
    # every command ever sent is finite
    assert all(np.all(np.isfinite(m.effort)) for _, m in ros.snapshot(cmds))
    # still working afterwards
    pub.publish(link(80, q=-0.05))
    c = wait_answer(ros, cmds, 80)
    assert np.all(np.isfinite(c.effort))
    assert all(p.alive() for p in procs.procs), procs.describe()


@pytest.fixture
def torque_alone(procs, ros):
    """Only the torque node: the test plays both the plant and the impedance node."""
    cmds = ros.collect(JointState, "motor_torque_cmd", qos.RECORD)
    pub_state = ros.publisher(JointState, "joint_states", qos.CONTROL_PUB)
    pub_tau_d = ros.publisher(JointState, "tau_d", qos.CONTROL_PUB)
    procs.start("torque_controller", TORQUE_MODULE)
    try:
        wait_for(lambda: pub_state.get_subscription_count() >= 1 and pub_tau_d.get_subscription_count() >= 1,
                 30.0, 0.05, "the torque node to subscribe")
        client = ros.param_client(TORQUE)
        ros.wait_diag(TORQUE, lambda d: True, 20.0)
    except BaseException:
        print(procs.describe())
        raise
    return pub_state, pub_tau_d, cmds, client


def test_bad_tau_d_is_refused_and_a_valid_pair_is_answered(ros, torque_alone, procs):
    pub_state, pub_tau_d, cmds, client = torque_alone
    limit = float(get_values(ros, client, ["tau_d_limit"])["tau_d_limit"])
    assert math.isfinite(limit) and limit > 0
    rej = Counter(ros, TORQUE, "rejected_tau_d")

    k = 100
    pub_state.publish(link(k, q=-0.05, qdot=0.1, tau_j=2.0))
    time.sleep(0.2)
    assert_no_answer(ros, cmds, k, wait=0.0)       # no tau_d for it yet: no command
    bad = [desired(k, tau_d=NAN), desired(k, tau_d=1.5 * limit), desired(k, tau_d=-1.5 * limit),
           desired(k, tau_d=1.0, tau_d_dot=NAN), desired(k, tau_d=1.0, q_d=float("inf")),
           joint_state(NAMES, stamp(k), np.zeros(1), np.zeros(1), np.array([1.0, 1.0]))]
    for msg in bad:
        pub_tau_d.publish(msg)
        time.sleep(0.3)   # one at a time (the reader keeps one sample)
    assert_no_answer(ros, cmds, k)
    assert rej.wait_increase(len(bad)) == len(bad)
    assert stamp(k) not in stamps_of(ros, cmds)

    # a valid tau_d with the same stamp: one finite command echoing the state's stamp
    pub_tau_d.publish(desired(k, tau_d=5.0, tau_d_dot=0.0, q_d=-0.1))
    c = wait_answer(ros, cmds, k)
    assert stamp_to_ns(c.header.stamp) == stamp(k)
    assert len(c.effort) == 1 and np.all(np.isfinite(c.effort))
    assert list(c.name) == NAMES

    # a state with a NaN is refused even when a valid tau_d for it is there
    srej = Counter(ros, TORQUE, "rejected_state")
    pub_tau_d.publish(desired(k + 1, tau_d=5.0))
    time.sleep(0.1)
    pub_state.publish(link(k + 1, q=NAN))
    assert srej.wait_increase(1) == 1
    assert stamp(k + 1) not in stamps_of(ros, cmds)
    # the next valid pair is answered again
    pub_state.publish(link(k + 2, q=-0.05))
    time.sleep(0.1)
    pub_tau_d.publish(desired(k + 2, tau_d=4.0))
    c = wait_answer(ros, cmds, k + 2)
    assert np.all(np.isfinite(c.effort))
    assert all(np.all(np.isfinite(m.effort)) for _, m in ros.snapshot(cmds))
    assert all(p.alive() for p in procs.procs), procs.describe()


def test_lockstep_plant_refuses_bad_commands_and_does_not_advance(procs, ros):
    link_states = ros.collect(JointState, "joint_states", qos.RECORD)
    motor_states = ros.collect(JointState, "motor_states", qos.RECORD)
    pub = ros.publisher(JointState, "motor_torque_cmd", qos.CONTROL_PUB)
    procs.start("plant", PLANT_MODULE, ["-p", "mode:=lockstep", "-p", f"rate_hz:={RATE}",
                                        "-p", "lockstep_timeout:=30.0"])
    try:
        wait_for(lambda: pub.get_subscription_count() >= 1, 30.0, 0.05, "the plant to subscribe")
        wait_for(lambda: ros.snapshot(link_states), 20.0, 0.05, "the plant's first state")
        d = ros.wait_diag(PLANT, lambda d: True, 20.0)
    except BaseException:
        print(procs.describe())
        raise
    assert d["mode"] == "lockstep"
    tau_m_max = float(get_values(ros, ros.param_client(PLANT), ["actuator.tau_m_max"])["actuator.tau_m_max"])
    rej = Counter(ros, PLANT, "rejected")
    bad = [joint_state(NAMES, 0, effort=np.array([NAN])),
           joint_state(NAMES, 0, effort=np.array([float("inf")])),
           joint_state(NAMES, 0, effort=np.array([1.5 * tau_m_max])),
           joint_state(NAMES, 0, effort=np.array([-1.01 * tau_m_max])),
           joint_state(NAMES, 0, effort=np.array([1.0, 1.0])),
           joint_state(NAMES, 0)]
    for msg in bad:
        pub.publish(msg)
        time.sleep(0.3)   # one at a time (the reader keeps one sample)
    assert rej.wait_increase(len(bad)) == len(bad)
    time.sleep(0.2)
    # it did not advance: every state is still the one of cycle 0, finite, at rest
    states = ros.snapshot(link_states)
    assert states and all(stamp_to_ns(m.header.stamp) == 0 for _, m in states)
    for _, m in states + ros.snapshot(motor_states):
        assert np.all(np.isfinite(m.position)) and np.all(np.isfinite(m.velocity)) and np.all(np.isfinite(m.effort))
    assert all(float(m.effort[0]) == 0.0 for _, m in ros.snapshot(motor_states))
    d = ros.next_diag(PLANT)
    assert d["t"] == 0.0 and d["cycles"] == 0, d

    # a valid command answering cycle 0 advances it by one period, applying that torque
    pub.publish(joint_state(NAMES, 0, effort=np.array([5.0])))
    m = wait_for(lambda: next((m for _, m in ros.snapshot(motor_states)
                               if stamp_to_ns(m.header.stamp) == stamp(1)), None), 5.0, 0.01,
                 "the plant to advance to cycle 1")
    assert float(m.effort[0]) == 5.0
    assert all(p.alive() for p in procs.procs), procs.describe()
    assert procs.stop() == {"plant": 0}, procs.describe()


def test_realtime_plant_does_not_apply_a_command_stamped_in_the_future(procs, ros):
    rate = 500.0
    motor_states = ros.collect(JointState, "motor_states", qos.RECORD)
    pub = ros.publisher(JointState, "motor_torque_cmd", qos.CONTROL_PUB)
    procs.start("plant", PLANT_MODULE, ["-p", "mode:=realtime", "-p", f"rate_hz:={rate}",
                                        "-p", "watchdog_cycles:=10"])
    wait_for(lambda: pub.get_subscription_count() >= 1, 30.0, 0.05, "the plant to subscribe")
    wait_for(lambda: len(ros.snapshot(motor_states)) > 50, 20.0, 0.05, "the plant to run")
    # one command "answering" a state 1000 s ahead of the plant, then nothing
    pub.publish(joint_state(NAMES, cycle_stamp_ns(int(1000 * rate), rate), effort=np.array([5.0])))
    time.sleep(1.0)
    recent = [float(m.effort[0]) for _, m in ros.snapshot(motor_states)[-100:]]
    # without a command answering its states the plant applies no torque (at the latest after
    # the watchdog), whatever the stamp of a stray message said
    assert all(e == 0.0 for e in recent), recent[-10:]
