"""Observation terms of a motion set (``mdp/multi_motion_command.py``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import torch

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.tasks.contact.mdp.multi_motion_command import MultiMotionCommand


def _cmd(env: ManagerBasedRLEnv, command_name: str) -> MultiMotionCommand:
    return cast("MultiMotionCommand", env.command_manager.get_term(command_name))


def episode_kind(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """(N, 5) the kind of episode, as 0/1 (privileged, critic only): object present, task
    label flipped, far keypoints, standing still, labels of the partner motion."""
    cmd = _cmd(env, command_name)
    return torch.stack((~cmd.removed, cmd.flip, cmd.far, cmd.stand, cmd.mixed), dim=1).float()


def motion_one_hot(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """(N, M) the world's motion as a one-hot (only when a task asks for it)."""
    return _cmd(env, command_name).motion_stats.one_hot(_cmd(env, command_name).motion)
