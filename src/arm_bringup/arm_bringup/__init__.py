"""Bringup of a scenario as a ROS 2 graph (``ros2 run arm_bringup bringup``)."""
