"""Bridges between real hardware and the twin's topics (ROS 2 managed nodes)."""
