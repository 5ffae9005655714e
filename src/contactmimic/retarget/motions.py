"""The ten authored motions of the paper (facts table), as keyframed sketches.

Sizes are G1-scale (the G1 is ~1.3 m tall: seats ~0.35 m, tables ~0.55 m). The robot
starts at the origin facing +x; objects are placed relative to it. Foot targets pin the
feet where they stand unless a motion moves one. Joint offsets add to the default stance
(robots/g1 DEFAULT_JOINT_POS); negative hip pitch flexes the hip, positive knee bends it,
positive waist pitch leans the torso forward, negative shoulder pitch raises the arm.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from contactmimic.objects.library import make_box, make_chair, make_table, make_whiteboard
from contactmimic.objects.parts import ObjectCfg
from contactmimic.retarget.authoring import Keyframe, MotionScript, Pose

STAND = Pose()
FEET = {"left_foot": (0.04, 0.118, 0.0), "right_foot": (0.04, -0.118, 0.0)}
"""Where the soles' keypoints (foot sites) are when standing at the origin."""


def _yaw(deg: float) -> tuple[float, float, float, float]:
    a = math.radians(deg) / 2.0
    return (math.cos(a), 0.0, 0.0, math.sin(a))


def combine(name: str, *objects: ObjectCfg) -> ObjectCfg:
    """One fixed object made of several (parts prefixed with each object's name where
    names clash), so a clip with a chair and a table stays a one-object clip."""
    import numpy as np

    from contactmimic.objects.parts import PrimitiveGeom

    names = [p for o in objects for p in o.part_names]
    parts: dict[str, tuple[PrimitiveGeom, ...]] = {}
    for obj in objects:
        w, x, y, z = obj.quat
        rot = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        for part, geoms in obj.parts.items():
            key = part if names.count(part) == 1 else f"{obj.name}_{part}"
            moved = []
            for g in geoms:
                pos = tuple(float(v) for v in rot @ np.asarray(g.pos) + np.asarray(obj.pos))
                gq = np.zeros(4)
                import mujoco

                mujoco.mju_mulQuat(gq, np.asarray(obj.quat), np.asarray(g.quat))
                moved.append(PrimitiveGeom(g.type, g.size, pos=pos, quat=tuple(gq)))
            parts[key] = tuple(moved)
    return ObjectCfg(
        name=name,
        kind="+".join(o.kind for o in objects),
        parts=parts,
        fixed=True,
        friction=objects[0].friction,
    )


def _feet(**override: tuple[float, float, float]) -> dict[str, tuple[float, float, float]]:
    return {**FEET, **override}


# ---------------------------------------------------------------- chair motions
SEAT_H = 0.35
CHAIR_X = -0.36  # seat centre behind the robot: it sits down backwards onto it
PELVIS_ON_SEAT = (CHAIR_X, 0.0, SEAT_H + 0.19 - 0.02)  # pelvis capsule 2 cm into the seat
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


def _chair(**kw: float) -> ObjectCfg:
    return make_chair(seat_height=SEAT_H, seat_size=(0.40, 0.42), pos=(CHAIR_X, 0.0, 0.0), **kw)


def _sit_down(t0: float) -> list[Keyframe]:
    seat = {**FEET, "pelvis": PELVIS_ON_SEAT}
    return [
        Keyframe(t0, STAND, FEET),
        Keyframe(t0 + 1.2, DOWN, FEET),
        Keyframe(t0 + 2.2, SIT, seat),
    ]


def _stand_up(t0: float) -> list[Keyframe]:
    return [Keyframe(t0 + 1.0, DOWN, FEET), Keyframe(t0 + 2.2, STAND, FEET)]


def sit_and_squat() -> MotionScript:
    seat = {**FEET, "pelvis": PELVIS_ON_SEAT}
    kfs = [
        Keyframe(0.0, STAND, FEET),
        *_sit_down(1.0),
        Keyframe(5.0, SIT, seat),
        *_stand_up(5.0),
        Keyframe(8.0, STAND, FEET),
    ]
    return MotionScript(
        "Sit-And-Squat",
        "stand, sit down on the seat, hold, rise",
        tuple(kfs),
        (_chair(),),
        "chair",
        ("seat",),
        ("pelvis",),
        inflation_m=None,
    )


def _lean(
    name: str, description: str, leans: list[tuple[float, float]], hold_end: float
) -> MotionScript:
    chair = _chair(backrest_height=0.45)
    back_front = CHAIR_X - 0.40 / 2 + 0.03  # backrest front face (x)
    seat = {**FEET, "pelvis": PELVIS_ON_SEAT}
    lean_pose = Pose(
        joints={
            "hip_pitch": -0.85,
            "knee": 0.85,
            "ankle_pitch": 0.3,
            "waist_pitch": -0.3,
            "shoulder_pitch": 0.2,
        },
        root_xy=(-0.35, 0.0),
        root_height=0.53,
    )
    touching = {**seat, "torso": (back_front + 0.07 - 0.05, 0.0, SEAT_H + 0.40)}
    kfs = [Keyframe(0.0, STAND, FEET), *_sit_down(0.8)]
    t = 3.0
    for start, dur in leans:
        kfs += [
            Keyframe(start, SIT, seat),
            Keyframe(start + 0.8, lean_pose, touching),
            Keyframe(start + 0.8 + dur, lean_pose, touching),
            Keyframe(start + 1.6 + dur, SIT, seat),
        ]
        t = start + 1.6 + dur
    kfs += [Keyframe(hold_end, SIT, seat), *_stand_up(hold_end)]
    kfs.append(Keyframe(hold_end + 2.5, STAND, FEET))
    del t
    return MotionScript(
        name, description, tuple(kfs), (chair,), "chair", ("backrest",), ("torso_link",)
    )


def lean_backrest_1() -> MotionScript:
    return _lean(
        "Lean-Backrest-I",
        "sit, lean back against the backrest, hold, sit up, rise",
        [(3.4, 1.6)],
        7.2,
    )


def lean_backrest_2() -> MotionScript:
    return _lean(
        "Lean-Backrest-II",
        "sit, lean back twice (short, then long), rise",
        [(3.1, 0.3), (5.2, 0.6)],
        7.5,
    )


def step_foot_chair() -> MotionScript:
    chair = make_chair(
        seat_height=0.28, seat_size=(0.40, 0.42), pos=(0.42, 0.0, 0.0), quat=_yaw(180.0)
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
    on_seat = _feet(right_foot=(0.38, -0.10, 0.28 - 0.01))
    above_seat = _feet(right_foot=(0.38, -0.10, 0.38))
    raised = _feet(right_foot=(0.15, -0.12, 0.40))
    kfs = (
        Keyframe(0.0, STAND, FEET),
        Keyframe(1.0, STAND, FEET),
        Keyframe(2.0, shift, FEET),
        Keyframe(2.8, lift, raised),
        Keyframe(3.4, lift, above_seat),
        Keyframe(4.0, lift, on_seat),
        Keyframe(5.6, lift, on_seat),
        Keyframe(6.2, lift, above_seat),
        Keyframe(6.8, lift, raised),
        Keyframe(7.6, shift, FEET),
        Keyframe(8.4, STAND, FEET),
        Keyframe(9.0, STAND, FEET),
    )
    return MotionScript(
        "Step-Foot-Chair",
        "shift weight, put the right foot on the seat, hold, step back down",
        kfs,
        (chair,),
        "chair",
        ("seat",),
        ("right_ankle_roll_link",),
    )


KICK_SHIFT = 0.11


def kick_chair() -> MotionScript:
    chair = make_chair(
        seat_height=SEAT_H,
        seat_size=(0.40, 0.42),
        pos=(0.55, 0.0, 0.0),
        quat=_yaw(180.0),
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
    hit = _feet(right_foot=(leg[0] - 0.06, leg[1] + 0.03, leg[2]))
    kfs = (
        Keyframe(0.0, STAND, FEET),
        Keyframe(1.0, STAND, FEET),
        Keyframe(2.0, shift, FEET),
        Keyframe(2.8, back, _feet(right_foot=(-0.10, -0.12, 0.12))),
        Keyframe(3.3, kick, hit),
        Keyframe(3.7, kick, hit),
        Keyframe(4.3, back, _feet(right_foot=(-0.02, -0.12, 0.10))),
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
        ("right_ankle_roll_link",),
    )


# ---------------------------------------------------------------- table motions
TABLE_H = 0.55


def sit_front_table() -> MotionScript:
    """Starts seated at the table (sitting down with the knees under the top needs a path
    a per-frame IK cannot plan): hands from the lap onto the top, hold, back."""
    table = make_table(height=TABLE_H, top_size=(0.6, 1.0), pos=(0.33, 0.0, 0.0))
    scene = combine("chair_table", _chair(), table)
    seat = {**FEET, "pelvis": PELVIS_ON_SEAT}
    reach = Pose(
        joints={**SIT.joints, "waist_pitch": 0.35, "shoulder_pitch": -1.0, "elbow": -0.3},
        root_xy=SIT.root_xy,
        root_height=SIT.root_height,
    )
    hands = {
        **seat,
        "left_hand": (0.10, 0.17, TABLE_H + 0.02),
        "right_hand": (0.10, -0.17, TABLE_H + 0.02),
    }
    over = {
        **seat,
        "left_hand": (-0.02, 0.20, TABLE_H + 0.15),
        "right_hand": (-0.02, -0.20, TABLE_H + 0.15),
    }
    kfs = (
        Keyframe(0.0, SIT, seat),
        Keyframe(1.0, SIT, seat),
        Keyframe(1.7, reach, over),
        Keyframe(2.4, reach, hands),
        Keyframe(4.4, reach, hands),
        Keyframe(5.1, reach, over),
        Keyframe(5.8, SIT, seat),
        Keyframe(6.6, SIT, seat),
    )
    return MotionScript(
        "Sit-Front-Table",
        "seated at the table: hands from the lap onto the top, hold, back to the lap",
        kfs,
        (scene,),
        "chair_table",
        ("top",),
        ("left_wrist_yaw_link", "right_wrist_yaw_link"),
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
        "pelvis": on_top,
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
        ("pelvis", "left_wrist_yaw_link", "right_wrist_yaw_link"),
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
    hands = _feet(left_hand=(0.42, 0.18, TABLE_H + 0.02), right_hand=(0.42, -0.18, TABLE_H + 0.02))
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
        ("left_wrist_yaw_link", "right_wrist_yaw_link"),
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
        return _feet(right_hand=(board_x - 0.02, y, z))

    kfs = [
        Keyframe(0.0, STAND, FEET),
        Keyframe(1.0, STAND, FEET),
        Keyframe(2.0, reach, _feet(right_hand=(board_x - 0.15, -0.15, z))),
        Keyframe(2.6, reach, at(-0.15)),
    ]
    t = 2.6
    for y in (0.10, -0.20, 0.10, -0.15):
        t += 0.9
        kfs.append(Keyframe(t, reach, at(y)))
    kfs += [
        Keyframe(t + 0.6, reach, _feet(right_hand=(board_x - 0.15, -0.15, z))),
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
        ("right_wrist_yaw_link",),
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
        return _feet(left_hand=(0.30, half_w + 0.01, z), right_hand=(0.30, -half_w - 0.01, z))

    lift_z = 0.55
    kfs = (
        Keyframe(0.0, STAND, FEET),
        Keyframe(0.8, STAND, FEET),
        Keyframe(
            2.2,
            squat,
            _feet(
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
        ("left_wrist_yaw_link", "right_wrist_yaw_link"),
    )


def box_pose_schedule(script: MotionScript) -> list[tuple[float, float]]:
    """(time, box centre height) keyframes of Pick-Up-Box: on the floor until grasped,
    carried with the hands from 3.2 s to 4.8 s, then held."""
    size = script.object().parts["surface"][0].size[2]
    return [(0.0, size), (3.2, size), (4.8, 0.55), (script.duration, 0.55)]


MOTIONS: dict[str, Callable[[], MotionScript]] = {
    "Wipe-Whiteboard": wipe_whiteboard,
    "Sit-Front-Table": sit_front_table,
    "Lean-Backrest-I": lean_backrest_1,
    "Lean-Backrest-II": lean_backrest_2,
    "Step-Foot-Chair": step_foot_chair,
    "Sit-On-Table": sit_on_table,
    "Lean-Against-Table": lean_against_table,
    "Sit-And-Squat": sit_and_squat,
    "Kick-Chair": kick_chair,
    "Pick-Up-Box": pick_up_box,
}
