"""Quadrotor simulator (paper section III.A, eqs. 1-8, Table II)."""
