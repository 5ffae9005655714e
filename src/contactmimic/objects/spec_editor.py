"""What the scene's builders share: the scene-editor type and the collision bits of every
geom that is not the robot's. The objects (``objects/mjcf.py``), the scene
(``sim/scene.py``) and the sensors (``sim/contact_sensors.py``) import it; it imports none
of them. It sits with the objects, the lowest of its users (``sim/spec_editor.py``
re-exports it)."""

from __future__ import annotations

from collections.abc import Callable

import mujoco

ENV_CONTYPE = 1
ENV_CONAFFINITY = 1
"""Collision bits of everything that is not the robot (floor, terrain, objects): it
collides with the robot's geoms (a robot's MJCF gives them contype 1, conaffinity 0, so
the robot does not collide with itself) and with each other."""

SpecEditor = Callable[[mujoco.MjSpec], None]
"""A function that adds things (an object, sensors) to the scene spec in place."""
