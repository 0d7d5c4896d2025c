"""Real hardware in the loop, the pure part (no rclpy): CAN signal maps and codecs."""
