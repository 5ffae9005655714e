"""Robot packages, installed from the repository folder robots/ as ``contactmimic.robots``:
one per robot, each with its MJCF, its constants and a ``robot_cfg()`` returning its
``RobotCfg`` (``sim/robot.py``: joints, default pose, PD gains, torque limits, action scale,
anchor, tracked and contact bodies). A scene names its robot in ``SceneCfg.robot``; there
is no default. Compiling the scene checks the MJCF's servos against the ``RobotCfg``'s
gains (``check_robot_gains``), and the deployment contract is written from it. The G1's is
``contactmimic.robots.g1.robot_cfg()``, the recipes that use it ``tasks/<family>/config/g1/``;
another robot is a package beside ``g1`` and its recipes a ``config/<robot>/`` folder of
each family."""
