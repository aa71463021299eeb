"""Layer 3 of the simulator: the plant as a ROS 2 node."""
