"""svea_msgs_py: the contract between svea nodes (topic names, QoS profiles, typed conversions to standard ROS 2 messages)."""

__version__ = "0.1.0"
