"""Pick-Box-From-Table: a free box on a fixed table (two entities); the hands take the box and
lift it off the top. Registers Pick-Box-From-Table, Pick-Box-From-Table-Keypoint-Only,
Pick-Box-From-Table-No-Aug and Pick-Box-From-Table-Onboard.

The clip's labels cover the parts of both entities (``table/top``, ``table/legs``,
``box/surface``); the task pairs are the wrists on ``box/surface``. Removal parks both.
"""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

PICK_BOX_FROM_TABLE = MotionSettings(
    name="Pick-Box-From-Table",
    clip=clip_path("pick_box_from_table"),
    far_clip=far_clips("pick_box_from_table"),
    mode="tp_fp",
    key_joint="left_shoulder_pitch_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(PICK_BOX_FROM_TABLE, ...)``."""

register_contact_motion(PICK_BOX_FROM_TABLE)
