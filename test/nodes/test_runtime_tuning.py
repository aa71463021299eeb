"""Runtime tuning from another process, through the parameter services (what
`ros2 param set` calls): the passivity guard couples the impedance node's K_p, K_d
with the torque node's sigma, both ways, via /parameter_events.

Only the torque and impedance node processes run (no plant): parameters do not need
the loop to be closed. Values are chosen with the core's own sufficient condition
(39) in the test, so the nodes' verdicts are checked against the same mathematics.
"""

from __future__ import annotations

import math

import pytest
from rcl_interfaces.msg import ParameterType

from svea_control.core.config import load_controller, load_system, resolve_config
from svea_control.core.params import ImpedanceGains
from svea_control.core.passivity import sufficient_condition
from svea_control.core.tuning import gains_from_sigma

from graph_util import IMPEDANCE, IMPEDANCE_MODULE, TORQUE, TORQUE_MODULE, approx_equal, get_values, set_one

SYSTEM = load_system(resolve_config("table2_svea", "systems"))
CTL = load_controller(resolve_config("sim_svea_tc_df", "controllers"), SYSTEM.actuator)
K_P = float(CTL.impedance.K_p[0])        # 100
K_D0 = float(CTL.impedance.K_d[0])       # 20
SIGMA0 = float(CTL.torque.sigma[0])      # 21.5443


def condition(K_d: float, sigma: float, K_p: float = K_P):
    """The sufficient condition (39) of SvEA TC-DF for these gains (rule (47))."""
    tg = gains_from_sigma("svea_tc_df", SYSTEM.actuator, [sigma], load_comp=1.0, gravity_ff=True)
    return sufficient_condition(SYSTEM.actuator, ImpedanceGains.create([K_p], [K_d], n=1), tg)


def holds(K_d: float, sigma: float) -> bool:
    return condition(K_d, sigma).satisfied


def start_both(procs, ros, args: list[str]):
    """The torque and impedance nodes started with ``args``, each up (its first diagnostics
    come 1 s after it started); their parameter clients."""
    torque = procs.start("torque_controller", TORQUE_MODULE, args)
    imp = procs.start("impedance_controller", IMPEDANCE_MODULE, args)
    tc, ic = ros.param_client(TORQUE), ros.param_client(IMPEDANCE)
    ros.wait_diag(TORQUE, lambda d: True, timeout=20.0)
    ros.wait_diag(IMPEDANCE, lambda d: True, timeout=20.0)
    assert torque.alive() and imp.alive(), procs.describe()
    return tc, ic


@pytest.fixture
def controllers(procs, ros):
    """The torque and impedance nodes as processes, their parameter clients ready,
    and both nodes up long enough to have matched each other's /parameter_events."""
    torque = procs.start("torque_controller", TORQUE_MODULE)
    imp = procs.start("impedance_controller", IMPEDANCE_MODULE)
    try:
        tc = ros.param_client(TORQUE)
        ic = ros.param_client(IMPEDANCE)
        # the first diagnostics message comes 1 s after each node started
        ros.wait_diag(TORQUE, lambda d: True, timeout=20.0)
        ros.wait_diag(IMPEDANCE, lambda d: True, timeout=20.0)
    except BaseException:
        print(procs.describe())
        raise
    assert torque.alive() and imp.alive(), procs.describe()
    return tc, ic


def wait_margin(ros, node: str, K_d: float, sigma: float) -> None:
    """Wait until ``node`` reports (/diagnostics) the passivity margin of (K_d, sigma):
    it then knows its peer's latest gains."""
    expected = condition(K_d, sigma).margin
    ros.wait_diag(node, lambda d: approx_equal(float(d.get("passivity_margin", math.nan)), expected),
                  timeout=8.0, what=f"{node} to report margin {expected:+.4f} (K_d={K_d:g}, sigma={sigma:g})")


def assert_refused_by_39(res) -> None:
    assert not res.successful
    assert "(39)" in res.reason, res.reason
    assert "margin" in res.reason, res.reason


def test_damping_change_breaking_39_is_refused_with_the_torque_nodes_sigma(ros, controllers):
    tc, ic = controllers
    # With the configured sigma, K_d = 0.2 violates (39): refused, naming the condition and its margin.
    assert not holds(0.2, SIGMA0)
    res = set_one(ros, ic, "damping", [0.2])
    assert_refused_by_39(res)
    assert get_values(ros, ic, ["damping"])["damping"] == pytest.approx([K_D0])

    # Lower sigma on the torque node (fine with K_d = 20) ...
    sigma1 = 8.5
    assert holds(K_D0, sigma1)
    res = set_one(ros, tc, "sigma", [sigma1])
    assert res.successful, res.reason
    wait_margin(ros, IMPEDANCE, K_D0, sigma1)
    # ... then K_d = 2 would be fine with the old sigma but violates (39) with the new one.
    assert holds(2.0, SIGMA0) and not holds(2.0, sigma1)
    res = set_one(ros, ic, "damping", [2.0])
    assert_refused_by_39(res)
    assert f"{condition(2.0, sigma1).margin:+.4f}" in res.reason, res.reason
    assert get_values(ros, ic, ["damping"])["damping"] == pytest.approx([K_D0])
    # A damping change that holds with the new sigma is accepted.
    assert holds(10.0, sigma1)
    res = set_one(ros, ic, "damping", [10.0])
    assert res.successful, res.reason
    assert get_values(ros, ic, ["damping"])["damping"] == pytest.approx([10.0])


def test_sigma_change_is_checked_against_the_impedance_nodes_new_damping(ros, controllers):
    tc, ic = controllers
    K_d1, sigma1 = 2.0, 8.5
    assert holds(K_d1, SIGMA0)                              # the damping change itself is fine
    assert holds(K_D0, sigma1) and not holds(K_d1, sigma1)  # sigma1: fine with the old K_d, not the new
    res = set_one(ros, ic, "damping", [K_d1])
    assert res.successful, res.reason
    wait_margin(ros, TORQUE, K_d1, SIGMA0)   # the torque node has seen the change (/parameter_events)
    res = set_one(ros, tc, "sigma", [sigma1])
    assert_refused_by_39(res)
    assert f"{condition(K_d1, sigma1).margin:+.4f}" in res.reason, res.reason
    assert get_values(ros, tc, ["sigma"])["sigma"] == pytest.approx([SIGMA0])
    # a sigma that holds with the new K_d (and whose sampled loop, the shipped chain of
    # Fig. 11 included, is stable: sigma 12 holds (39) but not that) is accepted
    assert holds(K_d1, 30.0)
    res = set_one(ros, tc, "sigma", [30.0])
    assert res.successful, res.reason
    assert get_values(ros, tc, ["sigma"])["sigma"] == pytest.approx([30.0])


def test_allow_unsafe_gains_applies_a_violating_change(ros, controllers):
    tc, ic = controllers
    assert not holds(0.2, SIGMA0)
    assert not set_one(ros, ic, "damping", [0.2]).successful
    res = set_one(ros, ic, "allow_unsafe_gains", True)
    assert res.successful, res.reason
    res = set_one(ros, ic, "damping", [0.2])
    assert res.successful, res.reason
    assert get_values(ros, ic, ["damping"])["damping"] == pytest.approx([0.2])
    # Both nodes report the violated condition and its (negative) margin on /diagnostics.
    wait_margin(ros, IMPEDANCE, 0.2, SIGMA0)
    wait_margin(ros, TORQUE, 0.2, SIGMA0)
    assert condition(0.2, SIGMA0).margin < 0
    d = ros.wait_diag(TORQUE, lambda d: d.get("combined_condition_violated") is True, timeout=4.0,
                      what="the torque node to report the combined violation")
    assert d["passivity_margin"] < 0

    # The same on the torque node: a sigma violating (39) with K_d = 20 is refused, then
    # applied with allow_unsafe_gains (set atomically with it).
    res = set_one(ros, ic, "damping", [K_D0])
    assert res.successful, res.reason
    wait_margin(ros, TORQUE, K_D0, SIGMA0)
    assert not holds(K_D0, 1.0)
    assert_refused_by_39(set_one(ros, tc, "sigma", [1.0]))
    from rclpy.parameter import Parameter
    resp = ros.result(tc.set_parameters_atomically([Parameter("allow_unsafe_gains", value=True),
                                                    Parameter("sigma", value=[1.0])]))
    assert resp.result.successful, resp.result.reason
    assert get_values(ros, tc, ["sigma"])["sigma"] == pytest.approx([1.0])


BAD_VALUES = [
    ("torque", "sigma", [-1.0]),
    ("torque", "sigma", [0.0]),
    ("torque", "sigma", [float("nan")]),
    ("torque", "sigma", [21.0, 21.0]),       # wrong length: one joint
    ("impedance", "damping", [float("nan")]),
    ("impedance", "damping", [20.0, 20.0]),
    ("impedance", "damping", [-5.0]),
    ("impedance", "stiffness", [float("inf")]),
    ("impedance", "stiffness", []),
    ("impedance", "q_d", [float("nan")]),
    ("impedance", "q_d", [10.0]),            # beyond q_d_limit (pi)
]


def test_bad_values_are_refused_naming_the_parameter(ros, controllers):
    from rclpy.parameter import Parameter

    tc, ic = controllers
    for node, name, value in BAD_VALUES:
        client = tc if node == "torque" else ic
        before = get_values(ros, client, [name])[name]
        (res,) = ros.result(client.set_parameters([Parameter(name, Parameter.Type.DOUBLE_ARRAY, value)])).results
        assert not res.successful, f"{node}: {name}={value} accepted"
        assert name in res.reason, f"{node}: {name}={value}: {res.reason}"
        after = get_values(ros, client, [name])[name]
        assert list(after) == pytest.approx(list(before)), f"{node}: {name} changed to {after}"


READ_ONLY = [("K_j", [1000.0]), ("tau_m_max", [1000.0]), ("D_j", [0.0]), ("B", [1.0]), ("rate_hz", 100.0)]


def test_hardware_and_structural_parameters_are_read_only(ros, controllers):
    tc, ic = controllers
    cases = [(c, n, v) for c in (tc, ic) for n, v in READ_ONLY] + [(tc, "law", "sea_tc_df"),
                                                                     (tc, "tau_d_limit", 1e9)]
    for client, name, value in cases:
        before = get_values(ros, client, [name])[name]
        res = set_one(ros, client, name, value)
        assert not res.successful, f"{client.remote_node_name}: {name} set to {value}"
        assert "read-only" in res.reason or "read only" in res.reason, res.reason
        assert get_values(ros, client, [name])[name] == before


def test_descriptors_document_every_parameter_and_ranges_are_enforced(ros, controllers):
    tc, ic = controllers
    for client in (tc, ic):
        names = list(ros.result(client.list_parameters()).result.names)
        assert {"K_j", "tau_m_max", "allow_unsafe_gains"} <= set(names)
        descs = ros.result(client.describe_parameters(names)).descriptors
        for d in descs:
            if d.name == "use_sim_time":   # rclpy's own
                continue
            assert d.description.strip(), f"{d.name} has no description"
        by = {d.name: d for d in descs}
        for ro in ("K_j", "tau_m_max", "B", "D_j"):
            assert by[ro].read_only, ro
        assert not by["allow_unsafe_gains"].read_only
    descs = {d.name: d for d in ros.result(tc.describe_parameters(
        ["load_comp", "sigma", "law", "fc_qdot"])).descriptors}
    (rng,) = descs["load_comp"].floating_point_range
    assert (rng.from_value, rng.to_value) == (0.0, 1.0)
    assert descs["load_comp"].type == ParameterType.PARAMETER_DOUBLE
    assert descs["sigma"].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert descs["law"].read_only
    (fc,) = descs["fc_qdot"].floating_point_range
    assert fc.from_value == 0.0 and fc.to_value == pytest.approx(1500.0)
    # out of range: refused by the descriptor's range, the value stays
    res = set_one(ros, tc, "load_comp", 1.5)
    assert not res.successful
    assert "load_comp" in res.reason or "range" in res.reason, res.reason
    assert get_values(ros, tc, ["load_comp"])["load_comp"] == 1.0
    # in range: accepted
    res = set_one(ros, tc, "load_comp", 0.9)
    assert res.successful, res.reason
    assert get_values(ros, tc, ["load_comp"])["load_comp"] == 0.9
    res = set_one(ros, tc, "fc_qdot", 2000.0)   # above Nyquist of the 3 kHz loop
    assert not res.successful


def test_filter_cutoff_change_is_accepted_and_nodes_keep_running(ros, controllers, procs):
    tc, ic = controllers
    res = set_one(ros, ic, "fc_qdot", 60.0)
    assert res.successful, res.reason
    res = set_one(ros, tc, "fc_thetadot", 60.0)
    assert res.successful, res.reason
    assert get_values(ros, ic, ["fc_qdot"])["fc_qdot"] == 60.0
    codes = procs.stop()
    assert codes == {"torque_controller": 0, "impedance_controller": 0}, procs.describe()


# -- the sampled guard: the control rate and the delay ------------------------------------------

@pytest.fixture
def controllers_500hz(procs, ros, request):
    """Both nodes at 500 Hz in separate processes (the guard assumes 1 cycle of delay);
    parametrised False: the guard with exact signals (guard_signal_chain off)."""
    args = ["-p", "rate_hz:=500.0"]
    if getattr(request, "param", True) is False:
        args += ["-p", "guard_signal_chain:=false"]
    torque = procs.start("torque_controller", TORQUE_MODULE, args)
    imp = procs.start("impedance_controller", IMPEDANCE_MODULE, args)
    tc, ic = ros.param_client(TORQUE), ros.param_client(IMPEDANCE)
    d = ros.wait_diag(TORQUE, lambda d: True, timeout=20.0)
    ros.wait_diag(IMPEDANCE, lambda d: True, timeout=20.0)
    assert torque.alive() and imp.alive(), procs.describe()
    assert int(d["guard_delay_cycles"]) == 1 and float(d["sampled_decay_rate"]) > 0.0, d
    return tc, ic


@pytest.mark.parametrize("controllers_500hz", [False], indirect=True)
def test_sampled_guard_refuses_a_sigma_the_sampled_loop_cannot_hold(ros, controllers_500hz):
    tc, ic = controllers_500hz
    # sigma = 8 meets (39) with K_d = 20, but at 500 Hz one cycle late the loop on the
    # joint's link (system file: M = 1, D_l = 0.01, motor friction 10), the law reading
    # exact signals, is unstable against some spring up to 1e4 Nm/rad (core/sampled.py,
    # checked in test_sampled.py)
    assert holds(K_D0, 8.0)
    res = set_one(ros, tc, "sigma", [8.0])
    assert not res.successful
    for part in ("500 Hz", "1 cycle(s) of delay", "spectral radius", "decay rate", "allow_unsafe_gains"):
        assert part in res.reason, res.reason
    assert get_values(ros, tc, ["sigma"])["sigma"] == pytest.approx([SIGMA0])
    # further from the (39) boundary the sampled loop holds: accepted
    res = set_one(ros, tc, "sigma", [9.0])
    assert res.successful, res.reason
    # the impedance node judges its own changes the same way (with the torque node's new sigma)
    wait_margin(ros, IMPEDANCE, K_D0, 9.0)
    assert holds(40.0, 9.0)
    res = set_one(ros, ic, "damping", [40.0])
    assert res.successful == bool(_sampled_ok(40.0, 9.0)), res.reason


def _sampled_ok(K_d: float, sigma: float, chain=None) -> bool:
    from svea_control.core.guard import SampledGuard, check_gains
    from svea_control.core.sampled import Link
    tg = gains_from_sigma("svea_tc_df", SYSTEM.actuator, [sigma], load_comp=1.0, gravity_ff=True)
    link = Link(M=SYSTEM.plant["M"], D_l=SYSTEM.plant["D_l"], D_m=SYSTEM.plant["motor_viscous"])
    return check_gains(SYSTEM.actuator, ImpedanceGains.create([K_P], [K_d], n=1), tg,
                       sampled=SampledGuard(500.0, 1, link, chain=chain)).accepted


def test_the_guard_judges_the_signal_chain_and_its_cut_off_changes(ros, controllers_500hz):
    """By default the guard's loop reads the signals of Fig. 11 with the controller's own
    low-passes (40 Hz on qdot and thetadot, 10 Hz on qddot): changes the exact-signal guard
    accepts are refused, and a cut-off change is judged like a gain change."""
    import dataclasses

    from svea_control.core.config import load_controller, resolve_config
    tc, ic = controllers_500hz
    chain = dataclasses.replace(load_controller(resolve_config("sim_svea_tc_df", "controllers"), SYSTEM.actuator).signal,
                                rate_hz=500.0)
    res = set_one(ros, tc, "sigma", [9.0])
    assert res.successful, res.reason
    wait_margin(ros, IMPEDANCE, K_D0, 9.0)
    # K_d = 40 with sigma 9: stable with exact signals, not through the chain
    assert _sampled_ok(40.0, 9.0) and not _sampled_ok(40.0, 9.0, chain)
    res = set_one(ros, ic, "damping", [40.0])
    assert not res.successful
    assert "the signals of Fig. 11, low-passed at qdot 40 Hz, qddot 10 Hz" in res.reason, res.reason
    # a 40 Hz qddot filter (10 Hz in force) makes sigma 9's loop unstable: refused, nothing changes
    assert not _sampled_ok(K_D0, 9.0, dataclasses.replace(chain, fc_qddot=40.0))
    res = set_one(ros, tc, "fc_qddot", 40.0)
    assert not res.successful
    assert "qddot 40 Hz" in res.reason and "UNSTABLE" in res.reason, res.reason
    assert get_values(ros, tc, ["fc_qddot"])["fc_qddot"] == pytest.approx(10.0)
    # one the loop holds is applied, and the guard judges what follows with it
    assert _sampled_ok(K_D0, 9.0, dataclasses.replace(chain, fc_qdot=20.0))
    res = set_one(ros, tc, "fc_qdot", 20.0)
    assert res.successful, res.reason
    assert get_values(ros, tc, ["fc_qdot"])["fc_qdot"] == pytest.approx(20.0)


# -- the sampled guard: the bench's linear effects from the system file ---------------------------

STRONGEST_BENCH = {"measurement_delay": 2, "actuation_delay": 2, "sensor_fn": 200.0, "current_loop_tc": 2e-3}


@pytest.fixture
def controllers_bench(procs, ros, tmp_path):
    """Both nodes on a system file whose bench section has the study's strongest linear
    effects, started with sigma 15 (which the sampled loop holds with them)."""
    import yaml

    from svea_control.core.config import config_dir
    d = yaml.safe_load((config_dir() / "systems" / "table2_svea.yaml").read_text())
    d["robot_description"] = str(config_dir() / "robots" / "svea_bench.urdf")
    d["bench"] = dict(STRONGEST_BENCH, tau_j_noise=0.01)        # the noise is not the guard's business
    f = tmp_path / "table2_svea_bench.yaml"
    f.write_text(yaml.safe_dump(d))
    c = yaml.safe_load((config_dir() / "controllers" / "sim_svea_tc_df.yaml").read_text())
    c["torque"]["sigma"] = 15.0
    cf = tmp_path / "sigma15.yaml"
    cf.write_text(yaml.safe_dump(c))
    return start_both(procs, ros, ["-p", f"system_file:={f}", "-p", f"controller_file:={cf}"])


def test_sampled_guard_takes_the_bench_effects_of_the_system_file(ros, controllers_bench):
    from svea_control.core.guard import SampledGuard, check_gains
    from svea_control.core.sampled import Bench, Link

    def accepted(sigma: float, bench: tuple) -> bool:
        tg = gains_from_sigma("svea_tc_df", SYSTEM.actuator, [sigma], load_comp=1.0, gravity_ff=True)
        link = Link(M=SYSTEM.plant["M"], D_l=SYSTEM.plant["D_l"], D_m=SYSTEM.plant["motor_viscous"])
        return check_gains(SYSTEM.actuator, ImpedanceGains.create([K_P], [K_D0], n=1), tg,
                           sampled=SampledGuard(3000.0, 1, link, bench=bench)).accepted

    bench = (Bench(2, 2, 200.0, 0.7, 2e-3),)
    # the paper's sigma passes the plain guard, not the one that knows the bench
    assert accepted(SIGMA0, ()) and not accepted(SIGMA0, bench) and accepted(12.0, bench)
    tc, _ = controllers_bench
    res = set_one(ros, tc, "sigma", [SIGMA0])
    assert not res.successful
    # the separate torque node's one cycle of delay plus the bench's two
    for part in ("signals 2 cycle(s) old", "a 200 Hz torque sensor", "a 2 ms current-loop lag", "3 cycle(s) of delay"):
        assert part in res.reason, res.reason
    res = set_one(ros, tc, "sigma", [12.0])
    assert res.successful, res.reason


@pytest.fixture
def arm_controllers(procs, ros):
    """Both nodes on the coupled two-link arm (planar2_svea: link_inertia per joint, the
    smallest M_jj(q) of its description, 0.29 and 0.125 kg m^2), at the shipped 3 kHz."""
    return start_both(procs, ros, ["-p", "system_file:=planar2_svea"])


def test_on_an_arm_each_joints_change_is_judged_on_its_own_link(ros, arm_controllers):
    _, ic = arm_controllers
    assert get_values(ros, ic, ["link_inertia"])["link_inertia"] == pytest.approx([0.2917, 0.125], rel=1e-3)
    # K_d = 80 on the light second link: its sampled loop is unstable against the stiff end
    # of the springs (a pole K_d / M_bb = 640 1/s, two periods from the sample time at 3 kHz);
    # the heavier first link holds the same damping
    res = set_one(ros, ic, "damping", [20.0, 80.0])
    assert not res.successful
    assert "on joint 1 (link inertia 0.125 kg m^2)" in res.reason, res.reason
    assert get_values(ros, ic, ["damping"])["damping"] == pytest.approx([20.0, 20.0])
    res = set_one(ros, ic, "damping", [80.0, 20.0])
    assert res.successful, res.reason
    assert get_values(ros, ic, ["damping"])["damping"] == pytest.approx([80.0, 20.0])
