"""The scene-editor type and the collision bits of the geoms that are not the robot's,
defined in ``objects/spec_editor.py`` (the objects' layer, below the simulator's) and
re-exported here for the scene and the sensors."""

from contactmimic.objects.spec_editor import ENV_CONAFFINITY as ENV_CONAFFINITY
from contactmimic.objects.spec_editor import ENV_CONTYPE as ENV_CONTYPE
from contactmimic.objects.spec_editor import SpecEditor as SpecEditor
