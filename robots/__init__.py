"""Robot models and constants (installed from the repository folder robots/). The G1 is
the default robot of a scene (``SceneCfg.robot_mjcf`` None); another robot is a package
beside ``g1`` with its MJCF and a ``RobotCfg``."""

from __future__ import annotations

from pathlib import Path


def default_robot_mjcf() -> Path:
    """The MJCF a scene compiles when it names none: the shipped G1."""
    from contactmimic.robots.g1 import constants

    return Path(constants.MJCF_PATH)
