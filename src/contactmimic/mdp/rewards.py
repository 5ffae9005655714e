"""Reward terms ``f(env, **params) -> (num_envs,)`` (weights live in the task config)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, cast

import torch

from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand
from contactmimic.utils.math import quat_error_magnitude

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def _motion(env: ManagerBasedRLEnv, command_name: str) -> MotionCommand:
    return cast(MotionCommand, env.command_manager.get_term(command_name))


def motion_anchor_position_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = ((cmd.anchor_pos_w - cmd.robot_anchor_pos_w) ** 2).sum(-1)
    return torch.exp(-err / std**2)


def motion_anchor_orientation_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = quat_error_magnitude(cmd.anchor_quat_w, cmd.robot_anchor_quat_w) ** 2
    return torch.exp(-err / std**2)


def motion_body_position_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = ((cmd.body_pos_relative_w - cmd.robot_body_pos_w) ** 2).sum(-1).mean(-1)
    return torch.exp(-err / std**2)


def motion_body_orientation_error_exp(
    env: ManagerBasedRLEnv, command_name: str, std: float,
) -> torch.Tensor:
    cmd = _motion(env, command_name)
    err = (quat_error_magnitude(cmd.body_quat_relative_w, cmd.robot_body_quat_w) ** 2).mean(-1)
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


def action_rate_l2(env: ManagerBasedRLEnv) -> torch.Tensor:
    am = env.action_manager
    return ((am.action - am.prev_action) ** 2).sum(-1)


def joint_pos_limits(env: ManagerBasedRLEnv) -> torch.Tensor:
    """Sum of squared violations (rad^2) of the soft joint limits (the paper's quadratic
    joint-limit term)."""
    q = env.robot.joint_pos
    lim = env.soft_joint_limits
    below = (lim[:, 0] - q).clamp(min=0.0)
    above = (q - lim[:, 1]).clamp(min=0.0)
    return (below**2 + above**2).sum(-1)


def undesired_contacts(
    env: ManagerBasedRLEnv, pair_names: Sequence[str], threshold: float = 1.0,
) -> torch.Tensor:
    """Number of listed contact pairs whose net force exceeds ``threshold`` newtons."""
    idx = env.constant(
        ("contact_index", tuple(pair_names)),
        lambda: torch.tensor([env.contacts.names.index(n) for n in pair_names], device=env.device),
    )
    force = env.contacts.force_magnitude()[:, idx]
    return (force > threshold).float().sum(-1)
