"""Start every world's episode at a chosen reference frame, between env steps.

Evaluation (``eval/rollout.py``), the viewer (``viewer/policy_session.py``) and ``cm-play``
(``rl/playback.py``) set episodes up by hand rather than by the env's random resets. They do
it through the env's and the command's public calls only, in this order: a reset (of every
world, or of those the env has just reset after their episode ended), the command writing
the chosen reference state (``place``), the kinematics and views refreshed after that state
write, episode counters and the action history cleared, and the observations recomputed so
the first action sees the state that was set up.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from tensordict import TensorDict

    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def start_episodes(env: ManagerBasedRLEnv, place: Callable[[torch.Tensor], None]) -> TensorDict:
    """Reset all worlds and start their episodes where ``place(mask)`` puts them (a
    command call such as ``start_episode(mask, 0, ...)`` or ``start_at(mask, 0)``);
    returns the observations of that state."""
    everyone = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)
    env.reset()
    return restart_episodes(env, place, everyone)


def restart_episodes(env: ManagerBasedRLEnv, place: Callable[[torch.Tensor], None],
                     worlds: torch.Tensor) -> TensorDict:
    """Start the episodes of ``worlds`` (a boolean mask of worlds the env has just reset,
    e.g. those whose episode ended in the last step) where ``place(worlds)`` puts them; the
    other worlds keep their state. Returns the observations of every world."""
    place(worlds)
    env.refresh_after_state_write(worlds)
    env.episode_length_buf.masked_fill_(worlds, 0)
    env.action_manager.reset(worlds)
    return env.refresh_observations()
