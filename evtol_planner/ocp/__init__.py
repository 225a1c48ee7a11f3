"""Optimal-control problem of the minimum-energy transition (paper section III.D, Table 3)."""
