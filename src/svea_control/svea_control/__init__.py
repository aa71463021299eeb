"""svea control: passive impedance control of SEA/SvEA joints through an inner torque loop (ROS-free core, tools, nodes)."""

__version__ = "0.1.0"
