"""Step-Foot-Chair: the right foot onto the chair seat and back. Registers Step-Foot-Chair,
Step- Foot-Chair-Keypoint-Only, Step-Foot-Chair-No-Aug and Step-Foot-Chair-Onboard."""

from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_path,
    far_clips,
    register_contact_motion,
)

STEP_FOOT_CHAIR = MotionSettings(
    name="Step-Foot-Chair",
    clip=clip_path("step_foot_chair"),
    far_clip=far_clips("step_foot_chair"),
    mode="balanced",
    key_joint="left_hip_pitch_joint",
)
"""The motion's settings, importable: ``dataclasses.replace(STEP_FOOT_CHAIR, p_flip=0.3)``."""

register_contact_motion(STEP_FOOT_CHAIR)
