"""The collision bits of every geom that is not the robot's (floor, terrain, objects), in a
module of their own so that a robot's constants read them without importing the objects or
the simulator (the deploy processes load no torch)."""

from __future__ import annotations

ENV_CONTYPE = 1
ENV_CONAFFINITY = 1
"""Collision bits of everything that is not the robot: it collides with the robot's geoms (a
robot's MJCF gives them contype 1, conaffinity 0, so the robot does not collide with itself)
and with each other."""
