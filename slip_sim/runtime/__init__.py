"""Tick-by-tick execution of the models: the core the ROS simulator node wraps (no ROS imports)."""
