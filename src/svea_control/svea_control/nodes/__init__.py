"""Layer 3: thin rclpy shells around the core (parameters in, messages in/out, one
core call per cycle).  No control math lives here."""
