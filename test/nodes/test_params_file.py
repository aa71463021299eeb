"""The shipped ROS params file starts every node of the simulated stack, as
`ros2 run <pkg> <exe> --ros-args --params-file config/ros/sim_main.yaml` would."""

from __future__ import annotations

import time

from graph_util import wait_for

MODULES = {"plant": "svea_sim.nodes.plant", "torque_controller": "svea_control.nodes.torque_controller",
           "impedance_controller": "svea_control.nodes.impedance_controller"}


def test_shipped_params_file_starts_every_node(procs, repo_root):
    params = repo_root / "config" / "ros" / "sim_main.yaml"
    started = [procs.start(name, mod, ["--params-file", str(params)]) for name, mod in MODULES.items()]
    wait_for(lambda: all("ready" in p.output() for p in started), timeout=30.0, what="every node logs 'ready'")
    time.sleep(0.5)
    assert all(p.alive() for p in started), procs.describe()
    codes = procs.stop(started)
    assert codes == {name: 0 for name in MODULES}, procs.describe()


def test_shipped_params_file_starts_the_composed_process(procs, repo_root):
    params = repo_root / "config" / "ros" / "sim_main.yaml"
    p = procs.start("control_node", "svea_control.nodes.control_node", ["--params-file", str(params)])
    wait_for(lambda: "plant ready" in p.output(), timeout=30.0, what="the composed process to start")
    time.sleep(0.5)
    assert p.alive(), procs.describe()
    assert procs.stop([p]) == {"control_node": 0}, procs.describe()


def test_robot_params_file_is_valid_up_to_opening_the_bus(procs, repo_root):
    # no SocketCAN here: every parameter of the robot file is accepted, and the process
    # ends with exit 2 naming the bus it could not open
    params = repo_root / "config" / "ros" / "robot_can.yaml"
    p = procs.start("control_node", "svea_control.nodes.control_node", ["--params-file", str(params)])
    assert p.wait(60.0) == 2, p.output()[-3000:]
    assert "cannot open CAN socketcan:can0" in p.output(), p.output()[-3000:]


def test_robot_canfd_params_file_is_valid_up_to_opening_the_fd_bus(procs, repo_root):
    # 3 kHz on dlr_bench_fd fits the CAN FD bus; no SocketCAN here, so the node ends with
    # exit 2 naming the interface and the command that brings it up for FD
    params = repo_root / "config" / "ros" / "robot_canfd.yaml"
    p = procs.start("control_node", "svea_control.nodes.control_node", ["--params-file", str(params)])
    assert p.wait(60.0) == 2, p.output()[-3000:]
    out = p.output()
    assert "cannot open CAN socketcan:can0: no CAN interface 'can0'" in out, out[-3000:]
    assert "ip link set can0 up type can bitrate 1000000 dbitrate 5000000 fd on" in out, out[-3000:]
    assert "cannot run at" not in out


def test_robot_arm_params_file_is_valid_up_to_opening_the_fd_bus(procs, repo_root, tmp_path):
    # seven joints at 1 kHz fit dlr_arm_fd's shared command with a receive window of 0.8
    # periods; no SocketCAN here, so the node ends with exit 2 naming the FD command
    params = repo_root / "config" / "ros" / "robot_arm_canfd.yaml"
    p = procs.start("control_node", "svea_control.nodes.control_node", ["--params-file", str(params)])
    assert p.wait(60.0) == 2, p.output()[-3000:]
    out = p.output()
    assert "cannot open CAN socketcan:can0" in out and "fd on" in out and "cannot run at" not in out, out[-3000:]
    # with the default window (0.6 periods) the states do not fit, and the node says so first
    text = params.read_text().replace("rx_budget: 0.8", "rx_budget: 0.6")
    narrow = tmp_path / "arm_narrow.yaml"
    narrow.write_text(text)
    p = procs.start("control_node_narrow", "svea_control.nodes.control_node", ["--params-file", str(narrow)])
    assert p.wait(60.0) == 2, p.output()[-3000:]
    out = p.output()
    assert "profile dlr_arm_fd with 7 joints cannot run at 1000 Hz" in out and "receive window of 600 us" in out, \
        out[-3000:]
    assert "cannot open CAN" not in out


def test_robot_cia402_params_file_is_valid_up_to_opening_the_bus(procs, repo_root):
    # the CiA 402 profile and its EDS load and the rate fits the bus; no SocketCAN here
    params = repo_root / "config" / "ros" / "robot_cia402.yaml"
    p = procs.start("control_node", "svea_control.nodes.control_node", ["--params-file", str(params)])
    assert p.wait(60.0) == 2, p.output()[-3000:]
    out = p.output()
    assert "cannot open CAN socketcan:can0" in out and "cannot run at" not in out, out[-3000:]


def test_a_rate_the_can_bus_cannot_carry_is_refused(procs, repo_root, tmp_path):
    # the robot file at 3 kHz: dlr_bench's cycle does not fit a 1 Mbit/s bus, so the process
    # ends before it touches the bus, naming the numbers and the highest rate that fits
    text = (repo_root / "config" / "ros" / "robot_can.yaml").read_text().replace("rate_hz: 1000.0", "rate_hz: 3000.0")
    assert "rate_hz: 3000.0" in text
    params = tmp_path / "robot_3khz.yaml"
    params.write_text(text)
    p = procs.start("control_node", "svea_control.nodes.control_node", ["--params-file", str(params)])
    assert p.wait(60.0) == 2, p.output()[-3000:]
    out = p.output()
    assert "profile dlr_bench cannot run at 3000 Hz on a 1 Mbit/s bus" in out and "at most 1304 Hz" in out, out[-3000:]
    assert "cannot open CAN" not in out
