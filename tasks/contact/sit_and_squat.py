"""Sit-And-Squat: sitting down on a chair; without the chair, a squat (no inflation). Registers
Sit-And-Squat, Sit-And-Squat-Keypoint-Only, Sit-And-Squat-No-Aug and Sit-And-Squat-Onboard."""

from contactmimic.tasks.contact.settings import MotionSettings, clip_path, register_contact_motion

SIT_AND_SQUAT = MotionSettings(
    name="Sit-And-Squat",
    clip=clip_path("sit_and_squat"),
    far_clip=None,
    mode="balanced",
    key_joint="left_hip_pitch_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(SIT_AND_SQUAT, p_flip=0.3)``."""

register_contact_motion(SIT_AND_SQUAT)
