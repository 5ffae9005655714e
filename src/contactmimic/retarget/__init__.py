"""Retargeting tools: contact-label extraction from retargeted trajectories (``labels``);
whole-body IK from keypoint trajectories to G1 configurations and clips (``ik``)."""

from contactmimic.retarget.ik import (
    DEFAULT_KEYPOINT_FRAMES,
    KeypointTrack,
    RetargetCfg,
    RetargetResult,
    keypoints_from_qpos,
    qpos_to_clip,
    retarget,
)

__all__ = [
    "DEFAULT_KEYPOINT_FRAMES",
    "KeypointTrack",
    "RetargetCfg",
    "RetargetResult",
    "keypoints_from_qpos",
    "qpos_to_clip",
    "retarget",
]
