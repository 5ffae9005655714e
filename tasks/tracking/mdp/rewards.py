"""Reward terms of the tracking family ``f(env, **params) -> (num_envs,)``: exp(-error /
std^2) of the reference's anchor and tracked bodies (``motion_command.py``) against the
robot's."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import torch

from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand
from contactmimic.tasks.tracking.mdp.motion_errors import (
    anchor_pos_diff,
    anchor_rot_error,
    body_pos_diff,
    body_rot_error,
)

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def _motion(env: ManagerBasedRLEnv, command_name: str) -> MotionCommand:
    return cast(MotionCommand, env.command_manager.get_term(command_name))


def motion_anchor_position_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = (anchor_pos_diff(cmd) ** 2).sum(-1)
    return torch.exp(-err / std**2)


def motion_anchor_orientation_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = anchor_rot_error(cmd) ** 2
    return torch.exp(-err / std**2)


def motion_body_position_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = (body_pos_diff(cmd) ** 2).sum(-1).mean(-1)
    return torch.exp(-err / std**2)


def motion_body_orientation_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = (body_rot_error(cmd) ** 2).mean(-1)
    return torch.exp(-err / std**2)


def motion_body_lin_vel_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = ((cmd.body_lin_vel_w - cmd.robot_body_lin_vel_w) ** 2).sum(-1).mean(-1)
    return torch.exp(-err / std**2)


def motion_body_ang_vel_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = ((cmd.body_ang_vel_w - cmd.robot_body_ang_vel_w) ** 2).sum(-1).mean(-1)
    return torch.exp(-err / std**2)
