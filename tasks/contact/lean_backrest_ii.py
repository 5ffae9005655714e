"""Lean-Backrest-II: seated, two leans against the backrest. Registers Lean-Backrest-II, Lean-
Backrest-II-Keypoint-Only, Lean-Backrest-II-No-Aug and Lean-Backrest-II-Onboard."""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

LEAN_BACKREST_II = MotionSettings(
    name="Lean-Backrest-II",
    clip=clip_path("lean_backrest_ii"),
    far_clip=far_clips("lean_backrest_ii"),
    mode="balanced",
    key_joint="left_hip_pitch_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(LEAN_BACKREST_II, p_flip=0.3)``."""

register_contact_motion(LEAN_BACKREST_II)
