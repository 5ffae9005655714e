"""Wipe-Whiteboard: right hand on the whiteboard's board surface, wiping. Registers Wipe-
Whiteboard, Wipe-Whiteboard-Keypoint-Only, Wipe-Whiteboard-No-Aug and
Wipe-Whiteboard-Onboard."""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

WIPE_WHITEBOARD = MotionSettings(
    name="Wipe-Whiteboard",
    clip=clip_path("wipe_whiteboard"),
    far_clip=far_clips("wipe_whiteboard"),
    mode="tp_fp",
    key_joint="right_wrist_pitch_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(WIPE_WHITEBOARD, p_flip=0.3)``."""

register_contact_motion(WIPE_WHITEBOARD)
