"""Termination terms ``f(env, **params) -> (num_envs,) bool`` of any task: the time-out
and a diverged physics step."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def time_out(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.episode_length_buf >= env.max_episode_length


def diverged(env: ManagerBasedRLEnv) -> torch.Tensor:
    """The world's physics blew up in the last step (non-finite or out-of-bound state, see
    ``sim/divergence.py``); the guard already put it at rest, the reset restarts it."""
    return env.sim.diverged
