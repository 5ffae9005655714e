"""Unitree G1 29-DoF robot model (MJCF in g1.xml, constants in constants.py)."""
