"""Kick-Chair: the right foot kicks a free chair's front leg. Registers Kick-Chair,
Kick-Chair-Keypoint-Only, Kick-Chair-No-Aug and Kick-Chair-Onboard.
"""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

KICK_CHAIR = MotionSettings(
    name="Kick-Chair",
    clip=clip_path("kick_chair"),
    far_clip=far_clips("kick_chair"),
    mode="tp_fp",
    key_joint="right_knee_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(KICK_CHAIR, p_flip=0.3)``."""

register_contact_motion(KICK_CHAIR)
