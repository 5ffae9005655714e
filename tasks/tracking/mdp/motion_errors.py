"""The tracking errors of a motion command this step, computed once (``step_cache.py``):
the command's error metrics, the tracking rewards and the terminations read the same
differences of the reference and the robot."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from contactmimic.managers.step_cache import shared
from contactmimic.utils.math import quat_error_magnitude

if TYPE_CHECKING:
    from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand


def anchor_pos_diff(cmd: MotionCommand) -> torch.Tensor:
    """(N, 3) reference anchor position minus the robot's."""
    return shared(cmd, "anchor_pos_diff", lambda: cmd.anchor_pos_w - cmd.robot_anchor_pos_w)


def anchor_rot_error(cmd: MotionCommand) -> torch.Tensor:
    """(N,) rotation angle (rad) between the reference anchor and the robot's."""
    return shared(cmd, "anchor_rot_error",
                  lambda: quat_error_magnitude(cmd.anchor_quat_w, cmd.robot_anchor_quat_w))


def body_pos_diff(cmd: MotionCommand) -> torch.Tensor:
    """(N, bodies, 3) the robot-relative reference bodies minus the robot's."""
    return shared(cmd, "body_pos_diff", lambda: cmd.body_pos_relative_w - cmd.robot_body_pos_w)


def body_rot_error(cmd: MotionCommand) -> torch.Tensor:
    """(N, bodies) rotation angle (rad) between the robot-relative reference bodies and the
    robot's."""
    return shared(cmd, "body_rot_error",
                  lambda: quat_error_magnitude(cmd.body_quat_relative_w, cmd.robot_body_quat_w))


def update_error_metrics(cmd: MotionCommand) -> None:
    """The command's per-step error metrics (``error_*``), averaged per episode."""
    m, robot = cmd.metrics, cmd.env.robot
    m["error_anchor_pos"].copy_(anchor_pos_diff(cmd).norm(dim=-1))
    m["error_anchor_rot"].copy_(anchor_rot_error(cmd))
    m["error_body_pos"].copy_(body_pos_diff(cmd).norm(dim=-1).mean(-1))
    m["error_body_rot"].copy_(body_rot_error(cmd).mean(-1))
    m["error_joint_pos"].copy_((cmd.joint_pos - robot.joint_pos).norm(dim=-1))
    m["error_joint_vel"].copy_((cmd.joint_vel - robot.joint_vel).norm(dim=-1))
