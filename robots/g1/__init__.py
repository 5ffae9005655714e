"""Unitree G1 29-DoF robot model (MJCF in g1.xml, constants in constants.py)."""

from __future__ import annotations

from contactmimic.robots.g1 import constants
from contactmimic.sim.robot import RobotCfg


def robot_cfg() -> RobotCfg:
    """The G1 as the env sees it: its 29 joints, default pose, root and contact bodies."""
    return RobotCfg(
        joint_names=constants.JOINT_NAMES,
        root_body="pelvis",
        default_joint_pos=constants.DEFAULT_JOINT_POS,
        default_root_height=constants.DEFAULT_ROOT_HEIGHT,
        contact_bodies=constants.CONTACT_BODIES,
        contact_geoms=constants.CONTACT_GEOMS,
    )
