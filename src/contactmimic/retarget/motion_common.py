"""Shared pieces of the authored motions: stances, foot targets, the G1-scale chair and
its sit-down / stand-up keyframes, and combining objects into one."""

from __future__ import annotations

import math
from typing import Any

from mink import SO3

from contactmimic.objects.library import make_chair
from contactmimic.objects.parts import ObjectCfg
from contactmimic.retarget.authoring import Keyframe, Pose
from contactmimic.retarget.keypoints import ROOT_KEYPOINT

STAND = Pose()
FEET = {"left_foot": (0.04, 0.118, 0.0), "right_foot": (0.04, -0.118, 0.0)}
"""Where the soles' keypoints (foot sites) are when standing at the origin."""


def yaw_quat(deg: float) -> tuple[float, float, float, float]:
    """An object's heading: ``deg`` degrees about z, as a wxyz tuple for its config."""
    w, x, y, z = SO3.from_z_radians(math.radians(deg)).wxyz
    return (float(w), float(x), float(y), float(z))


def feet_with(**override: tuple[float, float, float]) -> dict[str, tuple[float, float, float]]:
    return {**FEET, **override}


# ---------------------------------------------------------------- chair motions
SEAT_H = 0.35
CHAIR_X = -0.36  # seat centre behind the robot: it sits down backwards onto it
PELVIS_ON_SEAT = (CHAIR_X, 0.0, SEAT_H + 0.19 - 0.02)  # pelvis capsule 2 cm into the seat
PELVIS_DEEP = (CHAIR_X - 0.07, 0.0, PELVIS_ON_SEAT[2])
"""Seated back on the seat: the longer hip-to-ankle reach opens the knees, so the thighs
lie flat enough to rest on the seat, and the pelvis is near the backrest."""
KNEE_AHEAD = 0.33
"""Knee targets of a seated G1 are this far ahead of the pelvis target and 3 cm below the
seat top: they bring the thighs down onto the seat (a seated person rests on the pelvis
and both thighs); the IK stops them at the surface."""
DOWN = Pose(
    joints={
        "hip_pitch": -0.9,
        "knee": 0.75,
        "ankle_pitch": -0.1,
        "waist_pitch": 0.5,
        "shoulder_pitch": -0.9,
    },
    root_xy=(-0.04, 0.0),
)
SIT = Pose(
    joints={
        "hip_pitch": -1.2,
        "knee": 0.85,
        "ankle_pitch": 0.3,
        "waist_pitch": 0.1,
        "shoulder_pitch": -0.2,
    },
    root_xy=(-0.33, 0.0),
    root_height=0.53,
)


def g1_chair(x: float = CHAIR_X, depth: float = 0.40, **kw: Any) -> ObjectCfg:  # Any: chair options
    return make_chair(seat_height=SEAT_H, seat_size=(depth, 0.42), pos=(x, 0.0, 0.0), **kw)


Vec3 = tuple[float, float, float]


def seated(pelvis: Vec3 = PELVIS_DEEP) -> dict[str, Vec3]:
    """Targets of a seated G1: feet on the floor, pelvis and thighs on the seat."""
    knee = (pelvis[0] + KNEE_AHEAD, 0.12, SEAT_H - 0.03)
    return {
        **FEET,
        ROOT_KEYPOINT: pelvis,
        "left_knee": knee,
        "right_knee": (knee[0], -knee[1], knee[2]),
    }


def sit_down(t0: float, seat: dict[str, Vec3] | None = None, sit: Pose | None = None
             ) -> list[Keyframe]:
    """Stand -> down -> seated with ``seat`` targets (default :func:`seated`) in the ``sit``
    sketch (default SIT)."""
    seat = seated() if seat is None else seat
    return [
        Keyframe(t0, STAND, FEET),
        Keyframe(t0 + 1.2, DOWN, FEET),
        Keyframe(t0 + 2.2, SIT if sit is None else sit, seat),
    ]


def stand_up(t0: float) -> list[Keyframe]:
    return [Keyframe(t0 + 1.0, DOWN, FEET), Keyframe(t0 + 2.2, STAND, FEET)]


# ---------------------------------------------------------------- table motions
TABLE_H = 0.55
