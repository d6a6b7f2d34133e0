"""Helpers of the qf command-line tools (run, inspect, analyse); not ROS nodes."""
