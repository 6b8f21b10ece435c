"""Trajectory design and nested PD control (paper section III.B-C, eqs. 9-12)."""
