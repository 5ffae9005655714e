"""The ten authored motions of the paper (facts table) and Pick-Box-From-Table (a box on a
table: two entities), as keyframed sketches.

Sizes are G1-scale (the G1 is ~1.3 m tall: seats ~0.35 m, tables ~0.55 m). The robot
starts at the origin facing +x; objects are placed relative to it. Foot targets pin the
feet where they stand unless a motion moves one. Joint offsets add to the default stance
(robots/g1 DEFAULT_JOINT_POS); negative hip pitch flexes the hip, positive knee bends it,
positive waist pitch leans the torso forward, negative shoulder pitch raises the arm.
"""

from __future__ import annotations

from collections.abc import Callable

from contactmimic.retarget.authoring import MotionScript
from contactmimic.retarget.motion_common import FEET, STAND
from contactmimic.retarget.motions_chair import (
    kick_chair,
    lean_backrest_1,
    lean_backrest_2,
    sit_and_squat,
    step_foot_chair,
)
from contactmimic.retarget.motions_table import (
    lean_against_table,
    pick_box_from_table,
    pick_up_box,
    sit_front_table,
    sit_on_table,
    wipe_whiteboard,
)

__all__ = ["FEET", "MOTIONS", "STAND"]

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
    "Pick-Box-From-Table": pick_box_from_table,
}
