"""Authored table, whiteboard and box motions: Sit-Front-Table, Sit-On-Table,
Lean-Against-Table, Wipe-Whiteboard, Pick-Up-Box, Pick-Box-From-Table."""

from __future__ import annotations

from contactmimic.objects.library import make_box, make_table, make_whiteboard
from contactmimic.retarget.authoring import Keyframe, MotionScript, Pose
from contactmimic.retarget.keypoints import ROOT_KEYPOINT
from contactmimic.retarget.motion_common import (
    DOWN,
    FEET,
    PELVIS_ON_SEAT,
    SIT,
    STAND,
    TABLE_H,
    feet_with,
    g1_chair,
    seated,
)
from contactmimic.robots.g1 import constants as g1


def sit_front_table() -> MotionScript:
    """Starts seated at the table (sitting down with the knees under the top needs a path
    a per-frame IK cannot plan): hands from the lap onto the top, hold, back."""
    # 7 cm above the standing table: the top's underside (0.58 m) clears the seated
    # thighs by more than the largest far inflation (10 cm), so every far variant is
    # reachable from the seat
    height = TABLE_H + 0.07
    table = make_table(height=height, top_size=(0.6, 1.0), pos=(0.33, 0.0, 0.0))
    seat = seated(PELVIS_ON_SEAT)
    reach = Pose(
        joints={**SIT.joints, "waist_pitch": 0.35, "shoulder_pitch": -1.0, "elbow": -0.3},
        root_xy=SIT.root_xy,
        root_height=SIT.root_height,
    )
    hands = {
        **seat,
        "left_hand": (0.10, 0.17, height + 0.02),
        "right_hand": (0.10, -0.17, height + 0.02),
    }
    over = {
        **seat,
        "left_hand": (-0.02, 0.20, height + 0.15),
        "right_hand": (-0.02, -0.20, height + 0.15),
    }
    kfs = (
        Keyframe(0.0, SIT, seat),
        Keyframe(0.6, SIT, seat),
        Keyframe(1.2, reach, over),
        Keyframe(1.8, reach, hands),
        Keyframe(6.8, reach, hands),
        Keyframe(7.4, reach, over),
        Keyframe(8.0, SIT, seat),
    )
    return MotionScript(
        "Sit-Front-Table",
        "seated at the table (pelvis and thighs on the seat): hands from the lap onto the "
        "top, rest them there, back to the lap",
        kfs,
        (g1_chair(), table),  # two entities: the chair it sits on, the table it reaches
        "table",
        ("top",),
        g1.HAND_BODIES,
    )


def sit_on_table() -> MotionScript:
    height = 0.36
    table = make_table(height=height, top_size=(0.6, 1.0), pos=(-0.38, 0.0, 0.0))
    on_top = (-0.20, 0.0, height + 0.19 - 0.02)
    sit = Pose(
        joints={**SIT.joints, "shoulder_pitch": 0.3, "shoulder_roll": 0.25},
        root_xy=(-0.22, 0.0),
        root_height=0.54,
    )
    seat = {
        **FEET,
        ROOT_KEYPOINT: on_top,
        "left_hand": (-0.22, 0.26, height + 0.02),
        "right_hand": (-0.22, -0.26, height + 0.02),
    }
    kfs = (
        Keyframe(0.0, STAND, FEET),
        Keyframe(0.8, STAND, FEET),
        Keyframe(2.0, DOWN, FEET),
        Keyframe(3.0, sit, seat),
        Keyframe(5.6, sit, seat),
        Keyframe(6.6, DOWN, FEET),
        Keyframe(7.8, STAND, FEET),
        Keyframe(8.4, STAND, FEET),
    )
    return MotionScript(
        "Sit-On-Table",
        "sit on the table's edge with both hands on the top, rise",
        kfs,
        (table,),
        "table",
        ("top",),
        (g1.ROOT_BODY, *g1.HAND_BODIES),
    )


def lean_against_table() -> MotionScript:
    table = make_table(height=TABLE_H, top_size=(0.6, 1.0), pos=(0.62, 0.0, 0.0))
    lean = Pose(
        joints={
            "hip_pitch": -0.55,
            "knee": 0.15,
            "ankle_pitch": 0.2,
            "waist_pitch": 0.3,
            "shoulder_pitch": -1.1,
            "elbow": -0.4,
        },
        root_xy=(-0.04, 0.0),
    )
    hands = feet_with(
        left_hand=(0.42, 0.18, TABLE_H + 0.02), right_hand=(0.42, -0.18, TABLE_H + 0.02)
    )
    kfs = (
        Keyframe(0.0, STAND, FEET),
        Keyframe(1.0, STAND, FEET),
        Keyframe(2.4, lean, hands),
        Keyframe(4.8, lean, hands),
        Keyframe(6.2, STAND, FEET),
        Keyframe(7.0, STAND, FEET),
    )
    return MotionScript(
        "Lean-Against-Table",
        "lean forward onto the table with both hands, hold, stand up",
        kfs,
        (table,),
        "table",
        ("top",),
        g1.HAND_BODIES,
    )


# ---------------------------------------------------------------- whiteboard, box
def wipe_whiteboard() -> MotionScript:
    board_x = 0.42
    board = make_whiteboard(
        board_size=(1.0, 0.6), board_bottom=0.65, foot_length=0.5, pos=(board_x, 0.0, 0.0)
    )
    reach = Pose(
        joints={
            "right_shoulder_pitch": -1.5,
            "right_elbow": -0.5,
            "right_shoulder_roll": -0.1,
            "left_shoulder_pitch": 0.1,
            "waist_pitch": 0.1,
        },
        root_xy=(0.0, 0.0),
    )
    z = 0.95

    def at(y: float) -> dict[str, tuple[float, float, float]]:
        return feet_with(right_hand=(board_x - 0.02, y, z))

    kfs = [
        Keyframe(0.0, STAND, FEET),
        Keyframe(1.0, STAND, FEET),
        Keyframe(2.0, reach, feet_with(right_hand=(board_x - 0.15, -0.15, z))),
        Keyframe(2.6, reach, at(-0.15)),
    ]
    t = 2.6
    for y in (0.10, -0.20, 0.10, -0.15):
        t += 0.9
        kfs.append(Keyframe(t, reach, at(y)))
    kfs += [
        Keyframe(t + 0.6, reach, feet_with(right_hand=(board_x - 0.15, -0.15, z))),
        Keyframe(t + 1.8, STAND, FEET),
        Keyframe(t + 2.4, STAND, FEET),
    ]
    return MotionScript(
        "Wipe-Whiteboard",
        "put the right hand on the board, wipe side to side four times, take it away",
        tuple(kfs),
        (board,),
        "whiteboard",
        ("board",),
        (g1.HAND_BODIES[1],),  # the right hand
    )


def pick_up_box() -> MotionScript:
    size = 0.24
    box = make_box(size=(size, 0.30, size), mass=1.5, pos=(0.30, 0.0, size / 2))
    squat = Pose(
        joints={
            "hip_pitch": -1.3,
            "knee": 1.4,
            "ankle_pitch": -0.35,
            "waist_pitch": 0.45,
            "shoulder_pitch": -0.9,
            "elbow": -0.5,
        },
        root_xy=(-0.12, 0.0),
    )
    hold = Pose(joints={"shoulder_pitch": -0.9, "elbow": 0.3, "waist_pitch": 0.05})
    half_w = 0.15

    def hands(z: float) -> dict[str, tuple[float, float, float]]:
        return feet_with(left_hand=(0.30, half_w + 0.01, z), right_hand=(0.30, -half_w - 0.01, z))

    lift_z = 0.55
    kfs = (
        Keyframe(0.0, STAND, FEET),
        Keyframe(0.8, STAND, FEET),
        Keyframe(
            2.2,
            squat,
            feet_with(
                left_hand=(0.30, half_w + 0.08, size / 2 + 0.02),
                right_hand=(0.30, -half_w - 0.08, size / 2 + 0.02),
            ),
        ),
        Keyframe(2.8, squat, hands(size / 2)),
        Keyframe(3.2, squat, hands(size / 2)),
        Keyframe(4.8, hold, hands(lift_z)),
        Keyframe(6.6, hold, hands(lift_z)),
    )
    return MotionScript(
        "Pick-Up-Box",
        "squat, grasp the box from both sides, lift it to the chest, hold",
        kfs,
        (box,),
        "box",
        ("surface",),
        g1.HAND_BODIES,
        # on the floor until grasped, carried with the hands from 3.2 s to 4.8 s, then held
        object_heights=((0.0, size / 2), (3.2, size / 2), (4.8, lift_z), (6.6, lift_z)),
    )


def pick_box_from_table() -> MotionScript:
    """Two entities: a free box on a fixed table. Reach, take the box between the hands,
    lift it 20 cm off the top, hold it."""
    size = (0.20, 0.28, 0.20)
    top_z = TABLE_H
    table = make_table(height=top_z, top_size=(0.5, 0.8), pos=(0.55, 0.0, 0.0))
    box_x, box_z, lift_z = 0.40, top_z + size[2] / 2, top_z + size[2] / 2 + 0.20
    box = make_box(size=size, mass=1.0, pos=(box_x, 0.0, box_z))
    half_w = size[1] / 2
    reach = Pose(joints={"shoulder_pitch": -0.75, "elbow": -0.1, "waist_pitch": 0.2})
    lift = Pose(joints={"shoulder_pitch": -1.05, "elbow": -0.05, "waist_pitch": 0.1})

    def hands(z: float, gap: float = 0.01) -> dict[str, tuple[float, float, float]]:
        return feet_with(left_hand=(box_x, half_w + gap, z), right_hand=(box_x, -half_w - gap, z))

    kfs = (
        Keyframe(0.0, STAND, FEET),
        Keyframe(0.8, STAND, FEET),
        Keyframe(2.0, reach, hands(box_z + 0.02, gap=0.08)),
        Keyframe(2.6, reach, hands(box_z)),
        Keyframe(3.0, reach, hands(box_z)),
        Keyframe(4.4, lift, hands(lift_z)),
        Keyframe(6.0, lift, hands(lift_z)),
    )
    return MotionScript(
        "Pick-Box-From-Table",
        "reach to the box on the table, take it between both hands, lift it off the top, "
        "hold it",
        kfs,
        (table, box),
        "box",
        ("surface",),
        g1.HAND_BODIES,
        object_heights=((0.0, box_z), (3.0, box_z), (4.4, lift_z), (6.0, lift_z)),
    )
