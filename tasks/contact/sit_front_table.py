"""Sit-Front-Table: seated at a table, both hands onto the table top. Registers
Sit-Front-Table, Sit-Front-Table-Keypoint-Only, Sit-Front-Table-No-Aug and
Sit-Front-Table-Onboard."""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

SIT_FRONT_TABLE = MotionSettings(
    name="Sit-Front-Table",
    clip=clip_path("sit_front_table"),
    far_clip=far_clips("sit_front_table"),
    mode="balanced",
    key_joint="waist_pitch_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(SIT_FRONT_TABLE, p_flip=0.3)``."""

register_contact_motion(SIT_FRONT_TABLE)
