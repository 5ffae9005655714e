"""Sit-On-Table: sitting on the table's edge, hands on the top (no removal). Registers Sit-On-
Table, Sit-On-Table-Keypoint-Only, Sit-On-Table-No-Aug and Sit-On-Table-Onboard."""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

SIT_ON_TABLE = MotionSettings(
    name="Sit-On-Table",
    clip=clip_path("sit_on_table"),
    far_clip=far_clips("sit_on_table"),
    mode="balanced",
    key_joint="waist_roll_joint",
    p_remove=0.0,
)
"""The motion's settings, importable: ``dataclasses.replace(SIT_ON_TABLE, p_flip=0.3)``."""

register_contact_motion(SIT_ON_TABLE)
