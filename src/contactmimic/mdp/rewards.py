"""Reward terms ``f(env, **params) -> (num_envs,)`` of any task (weights live in the task
config): action smoothness, joint limits, undesired contacts."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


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
    env: ManagerBasedRLEnv, sensor: str, threshold: float = 1.0,
) -> torch.Tensor:
    """Number of the pairs of contact sensor ``sensor`` (``SceneCfg.sensors``) whose net
    force exceeds ``threshold`` newtons."""
    force = env.scene.sensors[sensor].force_magnitude()
    return (force > threshold).float().sum(-1)
