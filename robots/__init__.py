"""Robot models and constants (installed from the repository folder robots/). A scene names
its robot in ``SceneCfg.robot``: the G1's is ``contactmimic.robots.g1.robot_cfg()``; another
robot is a package beside ``g1`` with its MJCF and a ``robot_cfg()`` returning its
``RobotCfg``."""
