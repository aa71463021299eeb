"""Recording runs to rosbag2-compatible MCAP and reading them back (no rclpy here,
except the recorder node itself in :mod:`svea_control.nodes.recorder`)."""
