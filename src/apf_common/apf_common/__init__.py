"""Shared ROS 2 plumbing: topic names, QoS profiles, parameters and the node entry point."""
