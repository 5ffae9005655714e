"""Unitree G1 29-DoF robot model (MJCF in g1.xml, constants in constants.py). Importing it
imports no torch (``RobotCfg`` is imported when ``robot_cfg`` is called): the deploy
controller reads ``constants`` without the simulator."""

from __future__ import annotations

from typing import TYPE_CHECKING

from contactmimic.robots.g1 import constants

if TYPE_CHECKING:
    from contactmimic.sim.robot import RobotCfg


def robot_cfg() -> RobotCfg:
    """The G1 as the env sees it: its MJCF, 29 joints, default pose, PD gains, action scale,
    anchor and tracked bodies, contact bodies, the bodies the recipes name and the key joints
    the paper's tables name."""
    from contactmimic.sim.robot import RobotCfg

    return RobotCfg(
        mjcf=constants.MJCF_PATH,
        joint_names=constants.JOINT_NAMES,
        root_body=constants.ROOT_BODY,
        default_joint_pos=constants.DEFAULT_JOINT_POS,
        default_root_height=constants.DEFAULT_ROOT_HEIGHT,
        kp=constants.KP,
        kd=constants.KD,
        effort=constants.EFFORT,
        action_scale=constants.ACTION_SCALE,
        anchor_body=constants.ANCHOR_BODY,
        tracked_bodies=constants.TRACKED_BODIES,
        contact_bodies=constants.CONTACT_BODIES,
        contact_geoms=constants.CONTACT_GEOMS,
        end_effector_bodies=constants.END_EFFECTOR_BODIES,
        undesired_contact_exempt=constants.UNDESIRED_CONTACT_EXEMPT,
        key_joints=constants.PAPER_KEY_JOINTS,
    )
