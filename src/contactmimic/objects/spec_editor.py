"""What the scene's builders share: the scene-editor type and the collision bits of every
geom that is not the robot's. The objects (``objects/mjcf.py``), the scene
(``sim/scene.py``) and the sensors (``sim/contact_sensors.py``) import it; it imports none
of them. It sits with the objects, the lowest of its users (``sim/spec_editor.py``
re-exports it)."""

from __future__ import annotations

from collections.abc import Callable

import mujoco

from contactmimic.utils.collision_bits import ENV_CONAFFINITY as ENV_CONAFFINITY
from contactmimic.utils.collision_bits import ENV_CONTYPE as ENV_CONTYPE

SpecEditor = Callable[[mujoco.MjSpec], None]
"""A function that adds things (an object, sensors) to the scene spec in place."""
