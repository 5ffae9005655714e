"""Pick-Up-Box: squat, grasp a free box from both sides, lift it. Registers Pick-Up-Box,
Pick-Up- Box-Keypoint-Only, Pick-Up-Box-No-Aug and Pick-Up-Box-Onboard."""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

PICK_UP_BOX = MotionSettings(
    name="Pick-Up-Box",
    clip=clip_path("pick_up_box"),
    far_clip=far_clips("pick_up_box"),
    mode="tp_fp",
    key_joint="left_shoulder_pitch_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(PICK_UP_BOX, p_flip=0.3)``."""

register_contact_motion(PICK_UP_BOX)
