"""``svea-bringup``: start the simulated stack as real ROS 2 processes, play a
scenario, stop everything cleanly and summarise the run.

    svea-bringup --out runs/demo                    # realtime, separate processes
    svea-bringup --mode lockstep --out runs/lock    # deterministic
    svea-bringup --deployment separate ...          # three processes over DDS

Deployments: ``composed`` (default) runs the joint and both controllers in one
process, ``control_node``, chained in one cycle; ``separate`` the plant (or
hardware), torque and impedance nodes in three processes.  They are started from a
generated ``--params-file`` (the configs of ``config/`` plus overrides), on loopback only
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in the caller's ``ROS_DOMAIN_ID``.
In lockstep mode the plant and the impedance node read the scenario file
themselves (deterministic); in realtime mode the scenario driver plays it.  An
observer node in this process records the cyclic topics; at the end every child
gets SIGINT and must exit with 0.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml

from svea_control.core import ConfigError
from svea_control.argtypes import int_in, parse_args, parser, positive
from svea_control.core.config import load_controller, load_system, load_yaml, resolve_config
from svea_control.core.scenario import load_scenario, seconds_to_ns
from svea_control.deployment import DEPLOYMENTS, MODULES, Deployment

from svea_control.nodes.common import SUMMARY_TAG, wall_timer
from svea_control.recording.bag import BagError, replace_bag

from .metrics import REALTIME_VERDICT, collision_verdict
from .simulator import SimResult

NODE_MODULES = {
    "plant": MODULES[("svea_sim", "plant")],
    "torque_controller": MODULES[("svea_control", "torque_controller")],
    "impedance_controller": MODULES[("svea_control", "impedance_controller")],
    "recorder": MODULES[("svea_control", "recorder")],
    "hardware": "svea_sim.nodes.hardware_sim",   # the hardware node on a virtual joint (CAN HAL path)
}
CLI_FLAGS = {"deployment": "--deployment", "joint": "--hardware", "mode": "--mode"}
JOINT_GROUP = "239.74.163.4"
JOINT_TRANSPORTS = ("unix", "udp_multicast")


def joint_bus_of(cfg: "RunConfig") -> tuple[str, str]:
    """(python-can interface, channel) between the hardware node and a virtual joint in its
    own process: a Unix datagram directory of this run's own (short: AF_UNIX paths are at
    most 107 bytes), or the multicast group."""
    if cfg.joint_transport == "udp_multicast":
        return "udp_multicast", JOINT_GROUP
    tag = hashlib.sha1(str(Path(cfg.out).resolve()).encode()).hexdigest()[:12]
    return "unix_dgram", f"/tmp/svea-can-{tag}"
"""The IPv4 multicast group of the joint-process bus (udp_multicast, inside a private network namespace)."""


def loopback_only() -> bool:
    """True inside a network namespace whose only interface is ``lo`` (``unshare -n``)."""
    try:   # /proc/net/dev is per network namespace (/sys/class/net is not remounted by unshare -n)
        lines = Path("/proc/net/dev").read_text().splitlines()[2:]
    except OSError:
        return False
    return {ln.split(":", 1)[0].strip() for ln in lines if ":" in ln} == {"lo"}
BAG_NAME = "run"
"""The recorder's bag directory in ``--out``: ``run/`` (metadata.yaml, run_0.mcap, ...); a previous
run's is replaced."""
LINK_GRACE_S = 0.5
"""Observer: seconds between its tau_d / motor_states readers matching and subscribing
joint_states (which releases the lockstep plant)."""


@dataclass
class RunConfig:
    """What to start and how."""

    mode: str = "realtime"
    rate_hz: float = 3000.0
    system: str = "table2_svea"
    controller: str = "sim_svea_tc_df"
    scenario: str = "main"
    duration: float | None = None
    deployment: str = "composed"
    executor: str = "events"
    out: Path = Path("runs/bringup")
    params_files: list[str] = field(default_factory=list)
    lead: float = 0.5
    record: bool = True
    mcap: bool = True          # the recorder node writes the bag directory out/run/
    scenario_driver: bool = True   # realtime: run() plays the scenario with a driver node (a joint_states reader)
    rt_priority: int = 0
    hardware: bool = False     # the hardware node + virtual joint (hardware_sim) instead of the plant node
    joint_process: bool = False   # with hardware: the virtual joint in its own process
    joint_transport: str = "unix"   # ... over unix_dgram (svea_sim.unix_bus) or udp_multicast (a cross-check)
    device_in_thread: bool = False   # with hardware: the virtual joint answers inside the host's send()
    can_profile: str = "dlr_bench"
    cpu_affinity: list[int] = field(default_factory=list)
    namespace: str = "/svea"
    timeout: float | None = None
    schedule_timeout: float = 45.0   # realtime: [s] after the bring-up, a scenario still unscheduled ends the run
    extra: dict[str, dict[str, Any]] = field(default_factory=dict)


def node_parameters(cfg: RunConfig, managed: bool = False) -> dict[str, dict[str, Any]]:
    """The generated params file content: one section per node FQN.

    ``managed``: the nodes wait in *unconfigured* for their lifecycle transitions (as
    :func:`run` drives them); otherwise each configures and activates itself."""
    sysp = str(resolve_config(cfg.system, "systems"))
    ctlp = str(resolve_config(cfg.controller, "controllers"))
    scnp = str(resolve_config(cfg.scenario, "scenarios"))
    system = load_system(sysp)
    ctl = load_controller(ctlp, system.actuator)
    scen = load_scenario(scnp, system.n)
    duration = cfg.duration if cfg.duration is not None else scen.duration
    lock = cfg.mode == "lockstep"
    driver = int(not lock and cfg.scenario_driver)
    common = {"system_file": sysp, "controller_file": ctlp, "executor": cfg.executor}
    plant = {"system_file": sysp, "executor": cfg.executor, "mode": cfg.mode, "rate_hz": float(cfg.rate_hz),
             "q0": scen.q0.tolist(), "duration": float(duration) if lock else 0.0,
             "scenario_file": scnp if lock else ""}
    if cfg.record:   # this process's observer reads every state (recording.npz, the verdict)
        plant["publish_rate_hz"] = 0.0
    if cfg.rt_priority:
        plant["rt_priority"] = int(cfg.rt_priority)
    if cfg.cpu_affinity:
        plant["cpu_affinity"] = [int(c) for c in cfg.cpu_affinity]
    sp = ctl.signal
    if abs(sp.rate_hz - cfg.rate_hz) > 1e-9:
        raise ConfigError("--rate", f"the controller file is tuned for {sp.rate_hz:g} Hz, the plant would run at "
                                    f"{cfg.rate_hz:g} Hz: give a controller file for that rate")
    dep = deployment_of(cfg)
    torque = dict(common, **dep.torque_controller())
    imp = dict(common, q_d=scen.q0.tolist(), scenario_file=scnp if lock else "")
    # joint_states readers: the stack's own (none when the controllers run in the joint's
    # cycle), the observer, the recorder, the driver
    flight = flight_recording(cfg)
    plant["min_subscribers"] = dep.joint_state_readers() + int(cfg.record) + int(cfg.mcap and not flight) + driver
    ns = cfg.namespace.rstrip("/")
    out = {f"{ns}/plant": plant, f"{ns}/torque_controller": torque, f"{ns}/impedance_controller": imp}
    if dep.hosts_controllers:
        out[f"{ns}/control_node"] = {**dep.control_node(), "executor": cfg.executor, "autostart": not managed,
                                     "record": flight}
    for d in (plant, torque, imp):
        d["autostart"] = not managed
    if cfg.hardware:
        out.pop(f"{ns}/plant")
        out[f"{ns}/hardware"] = {k: plant[k] for k in ("system_file", "executor", "rate_hz", "min_subscribers",
                                                        "autostart", "publish_rate_hz")
                                 if k in plant} | {"profile_file": cfg.can_profile,
                                                   **{k: plant[k] for k in ("rt_priority", "cpu_affinity")
                                                      if k in plant}}
        out[f"{ns}/virtual_joint"] = {"q0": [float(x) for x in scen.q0]}
        if cfg.joint_process:
            if cfg.joint_transport not in JOINT_TRANSPORTS:
                raise ConfigError("--joint-transport", f"expected one of {', '.join(JOINT_TRANSPORTS)}, got "
                                                       f"{cfg.joint_transport!r}")
            if cfg.joint_transport == "udp_multicast" and not loopback_only():
                raise ConfigError("--joint-transport", "udp_multicast binds every interface: run inside a "
                                                       "loopback-only network namespace (unshare -n; see "
                                                       "bench/loop_latency.py), or use unix")
            if lock:
                raise ConfigError("--joint-process", "the joint in its own process runs in realtime: lockstep runs "
                                                     "it in the hardware node's process")
            out[f"{ns}/hardware"].update(zip(("interface", "channel"), joint_bus_of(cfg)))
        if lock:   # the virtual joint answers each sync with no clock; it applies the scenario's tau_ext
            out[f"{ns}/hardware"].update(mode="lockstep", duration=float(duration))
            out[f"{ns}/virtual_joint"]["scenario_file"] = scnp
    if cfg.mcap:
        out[f"{ns}/recorder"] = {"output": str(cfg.out / BAG_NAME), "scenario_file": scnp, "executor": cfg.executor}
    if lock:   # node clocks, diagnostics stamps and recorder log times follow the joint's /clock
        for d in out.values():
            d["use_sim_time"] = True
    for node, extra in cfg.extra.items():
        out[f"{ns}/{node}"].update(extra)
    return {k: {"ros__parameters": v} for k, v in out.items()}


def flight_recording(cfg: RunConfig) -> bool:
    """Whether the run is recorded from the control process (the flight recorder: composed
    and split), rather than by a recorder process (separate)."""
    return bool(cfg.mcap) and deployment_of(cfg).hosts_controllers


def unscheduled_reason(driver: Any, waited_s: float) -> str:
    """Why the scenario driver has not scheduled the scenario yet (what it still waits for)."""
    missing = driver.readers_missing()
    if missing:
        why = ", ".join(f"{t} lacks {n} reader(s)" for t, n in missing.items())
        why += " (a set-point reader that never came: the recorder, when its recording failed: see stack.log)"
    elif not driver.saw_command:
        why = "no command seen on motor_torque_cmd"
    else:
        why = "not armed (the joint was not enabled)" if not driver.armed else "no state seen on joint_states"
    return f"not scheduled {waited_s:g} s after the bring-up: {why}"


def deployment_of(cfg: RunConfig) -> Deployment:
    """The deployment rules of a run (ConfigError named by the command-line flag)."""
    try:
        return Deployment(cfg.deployment, "can" if cfg.hardware else "sim", cfg.mode)
    except ConfigError as exc:
        raise ConfigError(CLI_FLAGS.get(exc.name, exc.name), exc.message) from None


def ros_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """Child environment: loopback-only discovery, unbuffered output."""
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log: Path
    cpu_s: float = math.nan


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a live process [s] (children excluded)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return math.nan


def start_children(cfg: RunConfig, params_file: Path, env: dict[str, str]) -> list[Child]:
    """Start the node processes (torque and impedance first; the plant waits for them anyway)."""
    extra: list[str] = []
    for f in cfg.params_files:
        extra += ["--params-file", str(f)]
    # the deployment's processes; the CAN joint runs as hardware_sim (the hardware node and
    # the virtual joint in one process, composed and split hosting the controllers as
    # control_node does), unless the joint has a process of its own (the hardware node alone)
    groups = []
    for proc in deployment_of(cfg).processes():
        module = proc.module
        if cfg.hardware and not cfg.joint_process and proc.name in ("control_node", "hardware"):
            module = NODE_MODULES["hardware"]
        groups.append(("stack" if proc.name == "control_node" else proc.name, module))
    flight = flight_recording(cfg)
    if cfg.mcap and not flight:
        groups = [("recorder", NODE_MODULES["recorder"])] + groups
    children = []
    if cfg.joint_process:   # the device side first, in a process of its own (as the joint is on the robot)
        system = load_system(resolve_config(cfg.system, "systems"))
        q0 = load_scenario(resolve_config(cfg.scenario, "scenarios"), system.n).q0
        log = cfg.out / "virtual_joint.log"
        iface, channel = joint_bus_of(cfg)
        cmd = [sys.executable, "-m", "svea_sim.virtual_device", "--interface", iface, "--channel",
               channel, "--rate", str(cfg.rate_hz), "--profile", cfg.can_profile, "--system",
               str(resolve_config(cfg.system, "systems")), "--q0", ",".join(repr(float(x)) for x in q0)]
        children.append(Child("virtual_joint", subprocess.Popen(cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT,
                                                                env=env), log))
    for name, module in groups:
        log = cfg.out / f"{name}.log"
        fh = open(log, "w")
        flags = ([f"--{cfg.deployment}"] if module == NODE_MODULES["hardware"] and cfg.deployment != "separate"
                 else [])
        if module == NODE_MODULES["hardware"] and cfg.device_in_thread:
            flags.append("--device-in-thread")
        if module == NODE_MODULES["hardware"] and flight and name == "stack":
            flags.append("--record")
        cmd = [sys.executable, "-m", module, *flags, "--ros-args", "--params-file", str(params_file), *extra]
        children.append(Child(name, subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env), log))
    return children


def stop_children(children: Sequence[Child], timeout: float = 20.0) -> dict[str, int | None]:
    """SIGINT every child (by PID), wait, SIGKILL what does not exit; return the exit codes.
    The device side (``virtual_joint``) goes last, as a drive is powered off after the
    stack that commands it: the stack's last cycles and its disable still reach it.
    The Fast DDS segments of children that did not end cleanly are removed (only theirs)."""
    from svea_control.dds_shm import remove_orphans, segments_of

    segments = {}
    codes: dict[str, int | None] = {}
    deadline = time.monotonic() + timeout
    for wave in ([c for c in children if c.name != "virtual_joint"], [c for c in children if c.name == "virtual_joint"]):
        for c in wave:
            c.cpu_s = _cpu_seconds(c.proc.pid)
            if c.proc.poll() is None:
                segments[c.name] = segments_of(c.proc.pid)
                c.proc.send_signal(signal.SIGINT)
        for c in wave:
            try:
                codes[c.name] = c.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                c.proc.kill()
                c.proc.wait()
                codes[c.name] = None
    remove_orphans(set().union(*(segments.get(c.name, set()) for c in children if codes[c.name] != 0)))
    return codes


def node_summaries(children: Sequence[Child]) -> dict[str, Any]:
    """The JSON summary line each node prints when it shuts down."""
    out: dict[str, Any] = {}
    for c in children:
        try:
            lines = c.log.read_text().splitlines()
        except OSError:
            continue
        for line in lines:
            if line.startswith(SUMMARY_TAG):
                try:
                    d = json.loads(line[len(SUMMARY_TAG):])
                except json.JSONDecodeError:
                    continue  # a line broken by other output: skip it, keep the rest
                out[d.pop("node")] = d
    return out


class Recording:
    """Arrays indexed by cycle, filled by the observer's callbacks."""

    FIELDS = ("q", "qdot", "tau_j", "theta", "thetadot", "tau_m", "tau_d", "q_d")

    def __init__(self, cycles: int, n: int) -> None:
        self.a = {f: np.full((cycles, n), np.nan) for f in self.FIELDS}
        self.cycles = cycles

    def gaps(self, upto: int) -> dict[str, int]:
        """Cycles below ``upto`` with no sample, per recorded signal."""
        return {f: int(np.isnan(v[:upto, 0]).sum()) for f, v in self.a.items()}

    def put(self, k: int, **vals: np.ndarray) -> None:
        if 0 <= k < self.cycles:
            for f, v in vals.items():
                self.a[f][k] = v


def make_observer(cfg: RunConfig, n: int, cycles: int, t0_ns: list[int | None]):
    """A node recording states, commands and tau_d (import of rclpy kept local)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from svea_msgs_py import qos, topics
    from svea_msgs_py.convert import joint_stamp_ns, stamp_to_ns

    class Observer(Node):
        def __init__(self) -> None:
            super().__init__("bringup_observer", namespace=cfg.namespace)
            self.rec = Recording(cycles, n)
            self.last_ns = -1
            q = qos.RECORD
            # plant time from /diagnostics (1 Hz) always; from every state only when recording,
            # so that a timing run adds no cycle-rate subscriber of its own
            self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._diag, qos.DIAGNOSTICS)
            if cfg.record:
                # joint_states last, once the others are matched: the lockstep plant starts
                # when joint_states has all its readers, and then nothing may be missed
                self._motor_sub = self.create_subscription(JointState, topics.MOTOR_STATES, self._motor, q)
                self._tau_d_sub = self.create_subscription(JointState, topics.TAU_D, self._tau_d, q)
                self._link_sub = None
                self._matched_at: float | None = None
                self._gate = wall_timer(self, 0.02, self._subscribe_link)

        def _subscribe_link(self) -> None:
            # matched on our side; the writers match us a little later (discovery is not
            # symmetric), and a volatile writer sends nothing it wrote before that: wait a grace period
            if self._tau_d_sub.get_publisher_count() < 1 or self._motor_sub.get_publisher_count() < 1:
                self._matched_at = None
                return
            now = time.monotonic()
            if self._matched_at is None:
                self._matched_at = now
            if now - self._matched_at >= LINK_GRACE_S:
                self._link_sub = self.create_subscription(JointState, topics.JOINT_STATES, self._link, qos.RECORD)
                self._gate.cancel()

        def _k(self, msg: JointState) -> int:
            base = t0_ns[0] or 0
            return int(round((stamp_to_ns(msg.header.stamp) - base) * cfg.rate_hz * 1e-9))

        def _link(self, msg: JointState) -> None:
            self.last_ns = max(self.last_ns, stamp_to_ns(msg.header.stamp))
            if cfg.record and t0_ns[0] is not None:
                self.rec.put(self._k(msg), q=msg.position, qdot=msg.velocity, tau_j=msg.effort)

        def _motor(self, msg: JointState) -> None:
            if t0_ns[0] is not None:
                self.rec.put(self._k(msg), theta=msg.position, thetadot=msg.velocity, tau_m=msg.effort)

        def _tau_d(self, msg: JointState) -> None:
            if t0_ns[0] is not None:
                self.rec.put(self._k(msg), tau_d=msg.effort, q_d=msg.position)

        def _diag(self, msg: DiagnosticArray) -> None:
            t = joint_stamp_ns(msg)
            if t is not None:
                self.last_ns = max(self.last_ns, t)

    return Observer()


def to_result(rec: Recording, rate_hz: float, scenario, tau_m_max: np.ndarray) -> SimResult:
    """The recording as a SimResult (so the offline metrics and plots apply)."""
    a = rec.a
    valid = ~np.isnan(a["q"][:, 0])
    last = int(np.flatnonzero(valid)[-1]) + 1 if valid.any() else 0
    k = np.arange(last)
    t = k / rate_hz
    from .analysis.metrics import ffill
    # the rare gaps (a lost sample) get the previous value, leading ones the first value
    cut = {f: ffill(v[:last]) for f, v in a.items()}
    qddot = np.gradient(cut["qdot"], 1.0 / rate_hz, axis=0) if last > 1 else np.zeros_like(cut["qdot"])
    tau_ext = np.array([scenario.tau_ext(ti) for ti in t]) if last else np.zeros((0, rec.a["q"].shape[1]))
    sat = np.abs(cut["tau_m"]) >= tau_m_max[None, :] * (1.0 - 1e-9)
    return SimResult(t, cut["q"], cut["qdot"], qddot, qddot, cut["theta"], cut["tau_j"], cut["tau_d"], cut["tau_m"],
                     cut["q_d"], tau_ext, sat, meta={"mode": "ros", "tau_m_max": tau_m_max.tolist(),
                                                     "last_step_time": scenario.last_step_time})


def run(cfg: RunConfig, log=print) -> dict[str, Any]:
    """Start, play, stop, summarise.  Returns the summary (also written to out/summary.json)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from svea_control.nodes.common import make_executor, spin_slice
    from svea_control.tools.lifecycle_manager import LifecycleError, LifecycleManager
    from svea_control.tools.scenario_driver import ScenarioDriver

    for f in cfg.params_files:   # a file the nodes could not parse would leave them unconfigured
        load_yaml(f)
    try:
        cfg.out.mkdir(parents=True, exist_ok=True)
        (cfg.out / ".write-test").touch()
        (cfg.out / ".write-test").unlink()
    except OSError as exc:
        raise ConfigError("--out", f"cannot write {cfg.out}: {exc.strerror or exc}") from None
    if cfg.mcap:   # out/run/ is this run's bag, as the rest of out/ is this run's
        try:
            if replace_bag(cfg.out / BAG_NAME):
                log(f"replacing the previous recording {cfg.out / BAG_NAME}")
        except (BagError, OSError) as exc:
            raise ConfigError("--out", str(exc)) from None
    params = node_parameters(cfg, managed=True)
    params_file = cfg.out / "params.yaml"
    params_file.write_text(yaml.safe_dump(params, sort_keys=False))
    system = load_system(resolve_config(cfg.system, "systems"))
    scen = load_scenario(resolve_config(cfg.scenario, "scenarios"), system.n)
    if cfg.duration is not None:
        scen = scen.with_duration(cfg.duration)
    cycles = int(round(scen.duration * cfg.rate_hz))
    env = ros_env()
    lock = cfg.mode == "lockstep"
    t0_ns: list[int | None] = [0 if lock else None]

    # no rclpy signal handlers: run() may be called inside another program (the tests), whose
    # SIGINT/SIGTERM must keep working; Ctrl-C raises KeyboardInterrupt here and the
    # finally below stops every child
    rclpy.init(args=["svea_bringup"], signal_handler_options=SignalHandlerOptions.NO)
    observer = make_observer(cfg, system.n, cycles, t0_ns)
    nodes = [observer]
    driver = None
    if not lock:
        # with --hardware the scenario is scheduled only once the joint is enabled
        driver = ScenarioDriver(scen, namespace=cfg.namespace, armed=not cfg.hardware,
                                parameter_overrides=[_param("lead", cfg.lead),
                                                     _param("system_file", str(resolve_config(cfg.system, "systems"))),
                                                     # every set-point reader: the impedance law (control_node
                                                     # hosts it) or the joint, and the recorder
                                                     _param("q_d_readers", 1 + int(cfg.mcap)),
                                                     _param("tau_ext_readers",
                                                            int(not cfg.joint_process) + int(cfg.mcap))])
        nodes.append(driver)
    ex = make_executor("events")
    for nd in nodes:
        ex.add_node(nd)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set() and rclpy.ok():
            spin_slice(ex, 0.05)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    wall0 = time.monotonic()
    children: list = []
    enabled: tuple[bool, str] | None = None
    lifecycle_error = ""
    schedule_error = ""
    ok_end = False
    try:   # from the first child on: whatever happens (Ctrl-C too), every child is stopped below
        children.extend(start_children(cfg, params_file, env))
        log(f"started {', '.join(f'{c.name} (pid {c.proc.pid})' for c in children)}; {cfg.mode} at {cfg.rate_hz:g} Hz")
        ns = cfg.namespace.rstrip("/")
        joint = f"{ns}/hardware" if cfg.hardware else f"{ns}/plant"
        try:
            mgr = LifecycleManager(observer, [f"{ns}/torque_controller", f"{ns}/impedance_controller", joint])
            mgr.wait(timeout=60.0)
            # the controllers first (they answer with zero until active), then the joint: the
            # plant's activation starts its cycle; the hardware's runs the enable handshake,
            # through ~/enable, which retries and reports the handshake's answer
            mgr.bring_up([f"{ns}/torque_controller", f"{ns}/impedance_controller"])
            mgr.bring_up([joint], activate=not cfg.hardware)
        except LifecycleError as exc:
            lifecycle_error = str(exc)
            log(f"lifecycle: {exc}")
            enabled = (False, lifecycle_error)
        if cfg.hardware and not lifecycle_error:
            enabled = enable_hardware(observer, cfg.namespace, children=children)
            log(f"hardware: {enabled[1]}")
            if enabled[0] and driver is not None:
                driver.arm()
        timeout = cfg.timeout if cfg.timeout is not None else 120.0 + (60.0 if lock else 3.0) * scen.duration
        end_ns = None
        t_up = time.monotonic()
        while time.monotonic() - wall0 < timeout:
            if any(c.proc.poll() is not None for c in children) or (enabled is not None and not enabled[0]):
                break
            if driver is not None and not driver.published and time.monotonic() - t_up > cfg.schedule_timeout:
                schedule_error = unscheduled_reason(driver, cfg.schedule_timeout)
                log(f"scenario: {schedule_error}")
                break
            if driver is not None and driver.t0_ns is not None:
                t0_ns[0] = driver.t0_ns
                end_ns = driver.end_ns
            elif lock:
                end_ns = seconds_to_ns(scen.duration)
            if end_ns is not None and observer.last_ns >= end_ns - 1.5e9 / cfg.rate_hz:
                ok_end = True
                break
            time.sleep(0.05)
        time.sleep(0.2)
    finally:
        wall = time.monotonic() - wall0
        stack = [c for c in children if c.name != "recorder"]
        codes = stop_children(stack)  # the recorder last, so that it sees the stack's final messages
        codes.update(stop_children([c for c in children if c.name == "recorder"]))
        stop.set()
        th.join(timeout=2.0)
        for nd in nodes:
            nd.destroy_node()
        ex.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()
        if cfg.hardware and cfg.joint_process and cfg.joint_transport == "unix":
            shutil.rmtree(joint_bus_of(cfg)[1], ignore_errors=True)   # the sockets of the children, gone with them
    summaries = node_summaries(children)
    res = to_result(observer.rec, cfg.rate_hz, scen, system.actuator.tau_m_max)
    summary: dict[str, Any] = {
        "mode": cfg.mode, "rate_hz": cfg.rate_hz, "deployment": cfg.deployment, "hardware": cfg.hardware,
        "executor": cfg.executor,
        "configs": {"system": cfg.system, "controller": cfg.controller, "scenario": cfg.scenario},
        "completed": ok_end, "wall_time_s": wall, "exit_codes": codes,
        "clean_shutdown": all(c == 0 for c in codes.values()),
        "cpu_percent": {c.name: 100.0 * c.cpu_s / wall if wall > 0 else math.nan for c in children},
        "nodes": summaries, "recorded_cycles": int(res.t.size),
    }
    if lifecycle_error:
        summary["lifecycle_error"] = lifecycle_error
    elif schedule_error:
        summary["schedule_error"] = schedule_error
    elif enabled is not None:
        summary["hardware_enable"] = {"success": enabled[0], "message": enabled[1]}
    rec = summaries.get(f"{cfg.namespace.rstrip('/')}/recorder")
    if rec is not None:
        summary["mcap"] = {"bag": rec.get("bag", ""), "files": rec.get("files", []), "messages": rec.get("messages", 0),
                           "per_topic": rec.get("per_topic", {}), "error": rec.get("error", "")}
    summary["gaps"] = observer.rec.gaps(res.t.size)
    if res.t.size and scen.duration - scen.last_step_time >= 0.5:
        v = collision_verdict(res, scen.last_step_time, **(REALTIME_VERDICT if cfg.mode == "realtime" else {}))
        summary.update(stable_after_collision=v.stable, saturation_fraction_after_collision=v.saturation_fraction,
                       bounce_peaks=v.bounce_peaks[:10])
    (cfg.out / "summary.json").write_text(json.dumps(_clean(summary), indent=2) + "\n")
    if cfg.record and res.t.size:
        np.savez_compressed(cfg.out / "recording.npz", t=res.t, q=res.q, qdot=res.qdot, theta=res.theta,
                            tau_j=res.tau_j, tau_d=res.tau_d, tau_m=res.tau_m, q_d=res.q_d)
        from .plots import plot_scenario
        plot_scenario(res, cfg.out / "scenario.png", f"ROS graph, {cfg.mode} at {cfg.rate_hz:g} Hz "
                      f"({cfg.deployment})")
    return summary


def enable_hardware(node: Any, namespace: str, timeout: float = 30.0, children: list | None = None,
                    ) -> tuple[bool, str]:
    """Call the hardware node's ~/enable (its handshake) from ``node`` (spun elsewhere) until
    it succeeds or ``timeout`` passes; returns (success, the last answer).

    The node refuses while its cycle waits for subscribers, and a handshake can time out
    while discovery still loads the machine: both are retried every 0.2 s.
    """
    from std_srvs.srv import Trigger
    cli = node.create_client(Trigger, f"{namespace.rstrip('/')}/hardware/enable")
    t_end = time.monotonic() + timeout
    if not cli.wait_for_service(timeout_sec=timeout):
        return False, "~/enable did not appear"
    msg, attempts = "~/enable gave no answer", 0
    while time.monotonic() < t_end:
        if children and any(c.proc.poll() is not None for c in children):
            return False, f"a node exited before the joint was enabled (last answer: {msg})"
        fut = cli.call_async(Trigger.Request())
        attempts += 1
        while not fut.done() and time.monotonic() < t_end:
            time.sleep(0.01)
        res = fut.result() if fut.done() else None
        if res is not None:
            msg = res.message
            if res.success:
                return True, msg + (f" (attempt {attempts})" if attempts > 1 else "")
        time.sleep(0.2)
    return False, f"not enabled within {timeout:g} s after {attempts} attempts: {msg}"


def _param(name: str, value: Any):
    from rclpy.parameter import Parameter
    return Parameter(name, value=value)


def _clean(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    return obj


def format_summary(s: dict[str, Any]) -> str:
    """Human-readable lines of a run summary."""
    p = s.get("nodes", {}).get("/svea/plant") or s.get("nodes", {}).get("/svea/hardware", {})
    dep = {"composed": "composed (one process, one cycle)", "separate": "separate processes",
           "split": "split (joint + torque loop in one cycle, impedance by topic)"}.get(
        s.get("deployment", ""), str(s.get("deployment")))
    lines = [f"run: {s['mode']} at {s['rate_hz']:g} Hz, {dep}, "
             f"{'completed' if s['completed'] else 'NOT completed'} in {s['wall_time_s']:.1f} s wall"]
    if p:
        def us(key: str) -> str:
            v = p.get(key)
            return "n/a" if v is None else f"{v:.0f} us"

        def pct(key: str) -> str:
            v = p.get(key)
            return "n/a" if v is None else f"{100 * v:.2f} %"
        lines.append(f"loop: {p.get('cycles', 0)} cycles, state->command latency p50 {us('latency_p50_us')},"
                     f" p99 {us('latency_p99_us')}, max {us('latency_max_us')}; late {pct('late_fraction')}, "
                     f"missing {pct('missing_fraction')}, stalls over 5 ms {p.get('stalls_over_5ms', 'n/a')}, "
                     f"watchdog trips {p.get('watchdog_trips', 0)}")
    tq = next((v for k, v in s.get("nodes", {}).items() if k.endswith("/torque_controller")), {})
    if "passivity_events" in tq:
        lines.append(f"torque_controller: passivity observer {tq['passivity_events']} event(s), "
                     f"{tq.get('energy_generated_J', 0.0):.4f} J generated at most, "
                     f"safe torque off by it {tq.get('passivity_stops', 0)}")
    if "lifecycle_error" in s:
        lines.append(f"error: {s['lifecycle_error']}")
    if "hardware_enable" in s:
        he = s["hardware_enable"]
        lines.append(f"hardware: {'enabled' if he['success'] else 'NOT enabled'}: {he['message']}")
    lines.append("cpu: " + ", ".join(f"{k} {v:.0f} %" for k, v in s["cpu_percent"].items() if v is not None))
    if "stable_after_collision" in s:
        lines.append(f"scenario: {'stable' if s['stable_after_collision'] else 'NOT stable'} after the collision, "
                     f"saturated {100 * s['saturation_fraction_after_collision']:.1f} % after it")
    m = s.get("mcap")
    if m is not None:
        lines.append(f"recording: {m.get('bag') or 'none'} ({len(m['files'])} part(s), {m['messages']} messages)"
                     + (f"; ERROR: {m['error']}" if m["error"] else ""))
    lines.append("shutdown: " + ", ".join(f"{k} exit {v}" for k, v in s["exit_codes"].items()))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = parser("svea-bringup", __doc__.split("\n\n")[0],
               examples=("svea-bringup --out runs/rt",
                         "svea-bringup --mode lockstep --out runs/lock",
                         "svea-bringup --deployment split --out runs/split",
                         "svea-bringup --deployment separate --rate 500 --controller sim_svea_tc_df_500hz",
                         "svea-bringup --hardware --out runs/can",
                         "svea-bringup --rt-priority 80 --cpu 1 --out runs/fifo"),
               exit_codes="0 the run completed and every process exited 0; 1 it did not (a transition refused, "
                          "the joint never enabled, a process failed); 2 bad input; 130 interrupted (Ctrl-C), "
                          "after every process it started was stopped")
    p.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime",
                   help="realtime: paced by the wall clock; lockstep: every cycle waits for its command, on /clock "
                        "(deterministic, bit-exact with the offline simulator)")
    p.add_argument("--rate", type=positive, default=3000.0, help="control rate [Hz]")
    p.add_argument("--system", default="table2_svea", help="system YAML (path or name under config/systems)")
    p.add_argument("--controller", default="sim_svea_tc_df",
                   help="controller YAML (path or name under config/controllers)")
    p.add_argument("--scenario", default="main", help="scenario YAML (path or name under config/scenarios)")
    p.add_argument("--duration", type=positive, default=None, help="override the scenario duration [s]")
    p.add_argument("--deployment", choices=DEPLOYMENTS, default="composed",
                   help="composed: the joint and both controllers in one process, one cycle (control_node); "
                        "split: the joint and the torque loop in one cycle, the impedance node in its own "
                        "process; separate: three processes over DDS")
    p.add_argument("--executor", choices=("events", "single"), default="events",
                   help="rclpy executor of every node: events (EventsExecutor) or single (SingleThreadedExecutor)")
    p.add_argument("--params-file", action="append", default=[], metavar="YAML",
                   help="extra ROS params file, applied after the generated one (repeatable)")
    p.add_argument("--out", default="runs/bringup",
                   help="directory for params.yaml, summary.json, the recording and plots")
    p.add_argument("--rt-priority", type=int_in(0, 99), default=0,
                   help="SCHED_FIFO priority of the joint's cycle thread (0: default policy)")
    p.add_argument("--cpu", type=int_in(0, 4095), action="append", default=[],
                   help="pin the joint's cycle thread to this CPU (repeatable)")
    p.add_argument("--no-record", action="store_true", help="the bring-up observes timing only, no recording.npz or plots (lighter)")
    p.add_argument("--no-mcap", action="store_true", help="do not start the MCAP recorder")
    p.add_argument("--hardware", action="store_true",
                   help="the hardware node over CAN with a virtual joint instead of the plant node (realtime)")
    p.add_argument("--can-profile", default="dlr_bench", help="with --hardware: the CAN profile (path or name under "
                   "config/can)")
    p.add_argument("--device-in-thread", action="store_true",
                   help="with --hardware: the virtual joint answers inside the hardware node's send(), as a joint "
                        "that answers at once (times the host side of the CAN path)")
    p.add_argument("--joint-process", action="store_true",
                   help="with --hardware (realtime): the virtual joint in its own process, as the joint is another "
                        "device on the robot")
    p.add_argument("--joint-transport", choices=JOINT_TRANSPORTS, default="unix",
                   help="with --joint-process: unix (Unix datagram sockets, what SocketCAN costs) or udp_multicast "
                        "(python-can's, a cross-check; only inside a loopback-only network namespace, unshare -n)")
    a = parse_args(p, argv)
    cfg = RunConfig(mode=a.mode, rate_hz=a.rate, system=a.system, controller=a.controller, scenario=a.scenario,
                    duration=a.duration, deployment=a.deployment, executor=a.executor, out=Path(a.out),
                    params_files=a.params_file, record=not a.no_record, mcap=not a.no_mcap, hardware=a.hardware,
                    joint_process=a.joint_process, joint_transport=a.joint_transport,
                    device_in_thread=a.device_in_thread,
                    can_profile=a.can_profile, rt_priority=a.rt_priority,
                    cpu_affinity=a.cpu)
    try:
        s = run(cfg)
    except ConfigError as exc:
        print(f"svea-bringup: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("svea-bringup: interrupted; every process it started was stopped", file=sys.stderr)
        return 130
    print(format_summary(s))
    print(f"summary, params and plots in {cfg.out}/" if cfg.record else
          f"summary and params in {cfg.out}/ (--no-record: for the verdict and plots, svea-analyze the recording)")
    return 0 if s["completed"] and s["clean_shutdown"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
