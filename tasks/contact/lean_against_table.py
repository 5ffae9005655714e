"""Lean-Against-Table: standing, leaning onto the table top with both hands. Registers Lean-
Against-Table, Lean-Against-Table-Keypoint-Only, Lean-Against-Table-No-Aug and
Lean-Against-Table-Onboard."""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

LEAN_AGAINST_TABLE = MotionSettings(
    name="Lean-Against-Table",
    clip=clip_path("lean_against_table"),
    far_clip=far_clips("lean_against_table"),
    mode="balanced",
    key_joint="waist_pitch_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(LEAN_AGAINST_TABLE, p_flip=0.3)``."""

register_contact_motion(LEAN_AGAINST_TABLE)
