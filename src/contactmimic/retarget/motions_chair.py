"""Authored chair motions: Sit-And-Squat, Lean-Backrest-I/II, Step-Foot-Chair, Kick-Chair."""

from __future__ import annotations

from contactmimic.objects.library import make_chair
from contactmimic.retarget.authoring import Keyframe, MotionScript, Pose
from contactmimic.retarget.motion_common import (
    CHAIR_X,
    FEET,
    PELVIS_ON_SEAT,
    SEAT_H,
    SIT,
    STAND,
    feet_with,
    g1_chair,
    seated,
    sit_down,
    stand_up,
    yaw_quat,
)
from contactmimic.robots.g1 import constants as g1


def sit_and_squat() -> MotionScript:
    seat = seated()
    kfs = [
        Keyframe(0.0, STAND, FEET),
        *sit_down(0.6),
        Keyframe(5.8, SIT, seat),
        *stand_up(5.8),
    ]
    return MotionScript(
        "Sit-And-Squat",
        "stand, sit down on the seat (pelvis and both thighs on it), hold, rise",
        tuple(kfs),
        (g1_chair(),),
        "chair",
        ("seat",),
        (g1.ROOT_BODY, *g1.THIGH_BODIES),
        inflations_m=(),
    )


def _lean(
    name: str, description: str, leans: list[tuple[float, float]], hold_end: float
) -> MotionScript:
    """Sit back in the seat (thighs on it), lean the chest and both upper arms back onto the
    backrest for each (start, hold) in ``leans``, rise. The G1's abdomen is behind its
    pelvis capsule when upright, so the back meets the backrest ~2 cm before the pelvis
    does: the pelvis rests on the seat, not on the backrest."""
    # A seat 0.34 m deep (front edge where the sitting chair has it): seated back against
    # the backrest, the G1's 0.3 m thighs still reach past the front edge, so the shins go
    # down in front of it with the feet flat.
    depth = 0.34
    x = CHAIR_X + (0.40 - depth) / 2
    chair = g1_chair(x, depth, backrest_height=0.45)
    back_front = x - depth / 2 + 0.03  # backrest front face (x)
    pelvis_x = back_front + 0.04
    seat = seated((pelvis_x, 0.0, PELVIS_ON_SEAT[2]))
    # the sketch sits where the pelvis target is, so its other keypoints agree with it
    sit = Pose(joints=SIT.joints, root_xy=(pelvis_x, 0.0), root_height=SIT.root_height)
    lean_pose = Pose(
        joints={
            "hip_pitch": -0.85,
            "knee": 0.85,
            "ankle_pitch": 0.3,
            "waist_pitch": -0.3,
            "shoulder_pitch": 0.2,
        },
        root_xy=(pelvis_x - 0.02, 0.0),
        root_height=0.53,
    )
    # chest and upper arms 1-2 cm behind the backrest's face: the IK stops them on it
    touching = {
        **seat,
        "torso": (back_front + 0.07 - 0.02, 0.0, SEAT_H + 0.40),
        "left_shoulder": (back_front + 0.04 - 0.01, 0.15, SEAT_H + 0.45),
        "right_shoulder": (back_front + 0.04 - 0.01, -0.15, SEAT_H + 0.45),
    }
    kfs = [Keyframe(0.0, STAND, FEET), *sit_down(0.8, seat, sit)]
    for start, dur in leans:
        kfs += [
            Keyframe(start, sit, seat),
            Keyframe(start + 0.8, lean_pose, touching),
            Keyframe(start + 0.8 + dur, lean_pose, touching),
            Keyframe(start + 1.6 + dur, sit, seat),
        ]
    kfs += [Keyframe(hold_end, sit, seat), *stand_up(hold_end)]
    kfs.append(Keyframe(hold_end + 2.5, STAND, FEET))
    return MotionScript(
        name,
        description,
        tuple(kfs),
        (chair,),
        "chair",
        ("backrest",),
        (g1.TORSO_BODY, *g1.SHOULDER_BODIES),
    )


def lean_backrest_1() -> MotionScript:
    return _lean(
        "Lean-Backrest-I",
        "sit back in the seat, lean back against the backrest, hold, sit up, rise",
        [(3.2, 2.4)],
        7.4,
    )


def lean_backrest_2() -> MotionScript:
    return _lean(
        "Lean-Backrest-II",
        "sit back in the seat, lean back twice (short, then long), rise",
        [(3.1, 0.3), (5.2, 0.6)],
        7.5,
    )


def step_foot_chair() -> MotionScript:
    chair = make_chair(
        seat_height=0.28, seat_size=(0.40, 0.42), pos=(0.42, 0.0, 0.0), quat=yaw_quat(180.0)
    )
    shift = Pose(
        joints={
            "left_hip_roll": 0.08,
            "right_hip_roll": 0.08,
            "left_ankle_roll": -0.08,
            "right_ankle_roll": -0.08,
        },
        root_xy=(0.0, 0.12),
    )
    lift = Pose(
        joints={
            "right_hip_pitch": -1.3,
            "right_knee": 1.4,
            "right_ankle_pitch": -0.1,
            "left_hip_roll": 0.08,
            "left_ankle_roll": -0.08,
            "waist_pitch": 0.1,
            "shoulder_pitch": -0.3,
        },
        root_xy=(0.03, 0.12),
    )
    on_seat = feet_with(right_foot=(0.38, -0.10, 0.28 - 0.01))
    above_seat = feet_with(right_foot=(0.38, -0.10, 0.38))
    raised = feet_with(right_foot=(0.15, -0.12, 0.40))
    kfs = (
        Keyframe(0.0, STAND, FEET),
        Keyframe(1.0, STAND, FEET),
        Keyframe(2.0, shift, FEET),
        Keyframe(2.8, lift, raised),
        Keyframe(3.4, lift, above_seat),
        Keyframe(4.0, lift, on_seat),
        Keyframe(7.0, lift, on_seat),
        Keyframe(7.6, lift, above_seat),
        Keyframe(8.2, lift, raised),
        Keyframe(9.0, shift, FEET),
        Keyframe(9.6, STAND, FEET),
        Keyframe(10.0, STAND, FEET),
    )
    return MotionScript(
        "Step-Foot-Chair",
        "shift weight, put the right foot on the seat, rest it there 3 s, step back down",
        kfs,
        (chair,),
        "chair",
        ("seat",),
        (g1.FEET_BODIES[1],),  # the right foot
    )


KICK_SHIFT = 0.11


def kick_chair() -> MotionScript:
    chair = make_chair(
        seat_height=SEAT_H,
        seat_size=(0.40, 0.42),
        pos=(0.55, 0.0, 0.0),
        quat=yaw_quat(180.0),
        fixed=False,
        mass=4.0,
    )
    # the chair faces the robot: its front legs are at x = 0.55 - 0.2 + 0.03
    leg = (0.55 - 0.20 + 0.01 + 0.02, -0.21 + 0.01 + 0.02, 0.10)
    shift = Pose(
        joints={
            "left_hip_roll": 0.08,
            "right_hip_roll": 0.08,
            "left_ankle_roll": -0.08,
            "right_ankle_roll": -0.08,
        },
        root_xy=(0.0, KICK_SHIFT),
    )
    back = Pose(
        joints={
            "right_hip_pitch": 0.4,
            "right_knee": 0.6,
            "left_hip_roll": 0.08,
            "left_ankle_roll": -0.08,
            "shoulder_pitch": -0.2,
        },
        root_xy=(0.0, KICK_SHIFT),
    )
    kick = Pose(
        joints={
            "right_hip_pitch": -0.7,
            "right_knee": -0.3,
            "left_hip_roll": 0.08,
            "left_ankle_roll": -0.08,
            "waist_pitch": -0.2,
        },
        root_xy=(0.0, KICK_SHIFT),
    )
    hit = feet_with(right_foot=(leg[0] - 0.06, leg[1] + 0.03, leg[2]))
    kfs = (
        Keyframe(0.0, STAND, FEET),
        Keyframe(1.0, STAND, FEET),
        Keyframe(2.0, shift, FEET),
        Keyframe(2.8, back, feet_with(right_foot=(-0.10, -0.12, 0.12))),
        Keyframe(3.3, kick, hit),
        Keyframe(3.7, kick, hit),
        Keyframe(4.3, back, feet_with(right_foot=(-0.02, -0.12, 0.10))),
        Keyframe(5.0, shift, FEET),
        Keyframe(6.0, STAND, FEET),
        Keyframe(6.8, STAND, FEET),
    )
    return MotionScript(
        "Kick-Chair",
        "swing the right foot into the chair's front leg, back",
        kfs,
        (chair,),
        "chair",
        ("legs",),
        (g1.FEET_BODIES[1],),  # the right foot
    )
