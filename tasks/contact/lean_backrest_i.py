"""Lean-Backrest-I: seated, the torso leans back against the backrest. Registers
Lean-Backrest-I, Lean-Backrest-I-Keypoint-Only, Lean-Backrest-I-No-Aug and
Lean-Backrest-I-Onboard."""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

LEAN_BACKREST_I = MotionSettings(
    name="Lean-Backrest-I",
    clip=clip_path("lean_backrest_i"),
    far_clip=far_clips("lean_backrest_i"),
    mode="balanced",
    key_joint="left_hip_pitch_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(LEAN_BACKREST_I, p_flip=0.3)``."""

register_contact_motion(LEAN_BACKREST_I)
