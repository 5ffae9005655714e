"""The G1's key joints: the joint whose torque cm-eval reports for a target, by the target's
first body (as the shipped motions' ``key_joint``). No simulator is imported."""

from __future__ import annotations

KEY_JOINTS: dict[str, str] = {
    "pelvis": "left_hip_pitch_joint",
    "torso_link": "waist_pitch_joint",
    **{
        f"{s}_{body}": f"{s}_{joint}"
        for s in ("left", "right")
        for body, joint in (
            ("hip_roll_link", "hip_pitch_joint"),
            ("knee_link", "knee_joint"),
            ("ankle_roll_link", "knee_joint"),
            ("shoulder_roll_link", "shoulder_pitch_joint"),
            ("wrist_yaw_link", "shoulder_pitch_joint"),
        )
    },
}
"""Contact body -> the joint cm-eval reports the torque of."""
DEFAULT_KEY_JOINT = "waist_pitch_joint"
"""The key joint of a target without bodies, or with a first body not in ``KEY_JOINTS``."""


def key_joint_for(target_bodies: list[str]) -> str:
    """The key joint (cm-eval) of a target, by its first body (``KEY_JOINTS``)."""
    return KEY_JOINTS.get(target_bodies[0], DEFAULT_KEY_JOINT) if target_bodies else (
        DEFAULT_KEY_JOINT)
