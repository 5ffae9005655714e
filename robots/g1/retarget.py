"""The G1's side of the offline retargeter (``retarget/ik_config.py``): the robot frame each
keypoint of the human marker set lands on, the feet the IK pins, and the joints whose
posture pull is stronger than the rest. Plain data: importing it imports neither mink nor
MuJoCo."""

from __future__ import annotations

from typing import Final

from contactmimic.robots.g1.constants import ROOT_BODY, TORSO_BODY

_Frame = tuple[str, str] | tuple[str, str, tuple[float, float, float]]

KEYPOINT_FRAMES: Final[dict[str, _Frame]] = {
    "pelvis": ("body", ROOT_BODY),
    "torso": ("body", TORSO_BODY, (0.0, 0.0, 0.2)),  # chest: the origin is at the waist
    "head": ("geom", "head_collision"),
    **{
        f"{s}_{kp}": frame
        for s in ("left", "right")
        for kp, frame in (
            ("hip", ("body", f"{s}_hip_roll_link")),
            ("knee", ("body", f"{s}_knee_link")),
            ("ankle", ("body", f"{s}_ankle_roll_link")),
            ("foot", ("site", f"{s}_foot")),
            ("toe", ("body", f"{s}_ankle_roll_link", (0.11, 0.0, -0.025))),
            ("shoulder", ("body", f"{s}_shoulder_roll_link")),
            ("elbow", ("body", f"{s}_elbow_link")),
            ("wrist", ("body", f"{s}_wrist_yaw_link")),
            ("hand", ("site", f"{s}_palm")),
        )
    },
}
"""Keypoint name -> (frame type, G1 frame name[, offset in that frame])."""

FEET: Final[dict[str, tuple[str, tuple[str, ...]]]] = {
    "left": ("left_ankle_roll_link", ("left_foot", "left_ankle", "left_toe")),
    "right": ("right_ankle_roll_link", ("right_foot", "right_ankle", "right_toe")),
}
"""Foot -> (G1 foot body that is pinned, keypoints that track that foot, first found)."""

JOINT_POSTURE_COSTS: Final[dict[str, float]] = {"waist_roll_joint": 0.5, "waist_yaw_joint": 0.5}
"""Joints whose posture pull is stronger than ``RetargetCfg.posture_cost``."""
