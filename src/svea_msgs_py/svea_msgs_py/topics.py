"""Names of the svea graph: namespace, nodes, topics and services.

All nodes live in :data:`NAMESPACE`; topic and service names below are relative to
it (so ``--ros-args -r __ns:=/other`` moves a whole stack).

=====================  ==========================  ==========================================
topic                  type                        content
=====================  ==========================  ==========================================
``joint_states``       sensor_msgs/JointState      link side: position q, velocity qdot,
                                                   effort tau_j (measured, per joint)
``motor_states``       sensor_msgs/JointState      motor side: position theta, velocity
                                                   thetadot, effort tau_m as applied
``tau_d``              sensor_msgs/JointState      desired joint torque (6): effort tau_d,
                                                   velocity d(tau_d)/dt, position q_d
``motor_torque_cmd``   sensor_msgs/JointState      effort tau_m; header.stamp echoes the
                                                   stamp of the state it answers
``q_d``                sensor_msgs/JointState      timed set-point: position q_d, effective
                                                   from header.stamp on
``tau_ext``            sensor_msgs/JointState      timed external torque (simulated plant):
                                                   effort, effective from header.stamp on
``passivity_observer`` sensor_msgs/JointState      the torque node's passivity observer: position
                                                   G, velocity the excess G - min G [J], effort
                                                   the added damping alpha [Nm s/rad]
``/diagnostics``       diagnostic_msgs/            loop rate, latency, late cycles, passivity
                       DiagnosticArray             margin, faults
``/clock``             rosgraph_msgs/Clock         simulated time (plant in lockstep mode)
=====================  ==========================  ==========================================
"""

from __future__ import annotations

NAMESPACE = "/svea"

# node names (inside NAMESPACE)
PLANT = "plant"
HARDWARE = "hardware"
TORQUE_CONTROLLER = "torque_controller"
IMPEDANCE_CONTROLLER = "impedance_controller"
RECORDER = "recorder"
SCENARIO_DRIVER = "scenario_driver"

# topics (relative to NAMESPACE unless absolute)
JOINT_STATES = "joint_states"
MOTOR_STATES = "motor_states"
TAU_D = "tau_d"
MOTOR_TORQUE_CMD = "motor_torque_cmd"
Q_D = "q_d"
TAU_EXT = "tau_ext"
PASSIVITY_OBSERVER = "passivity_observer"
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"

# services (relative to the node: ~/enable)
ENABLE = "~/enable"                        # std_srvs/Trigger
DISABLE = "~/disable"                      # std_srvs/Trigger: safe torque off
RESET = "~/reset"                          # std_srvs/Trigger: clear a latched drive fault (CiA 402 fault reset)
RESET_INTEGRATORS = "~/reset_integrators"  # std_srvs/Trigger


def fqn(name: str, namespace: str = NAMESPACE) -> str:
    """Fully qualified name of a node or relative topic in ``namespace``."""
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def joint_names(n: int, prefix: str = "joint") -> list[str]:
    """Default joint names ``joint1 .. jointN``."""
    return [f"{prefix}{i + 1}" for i in range(n)]
