"""Weighted reward terms (scaled by the control dt) with per-term episode sums."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from contactmimic.managers.base import ResolvedTerm
from contactmimic.managers.term_cfg import RewardTermCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


class RewardManager:
    def __init__(self, terms: dict[str, RewardTermCfg], env: ManagerBasedRLEnv) -> None:
        self.env = env
        self.terms = [ResolvedTerm(n, t, env) for n, t in terms.items() if t.weight != 0.0]
        n = env.num_envs
        self.reward_buf = torch.zeros(n, device=env.device)
        self.episode_sums = torch.zeros(len(self.terms), n, device=env.device)
        self.step_values = torch.zeros(len(self.terms), n, device=env.device)
        self.void: torch.Tensor | None = None
        """(N,) bool, worlds whose reward this step is void (the env points it at the
        simulator's diverged mask); subclasses overriding ``compute`` keep the signature."""

    @property
    def names(self) -> list[str]:
        return [t.name for t in self.terms]

    def compute(self, dt: float) -> torch.Tensor:
        """The step's reward; worlds in the bool mask ``void`` (diverged, set by the env)
        get zero, in the episode sums too."""
        for i, term in enumerate(self.terms):
            weight = term.cfg.weight
            torch.mul(term(self.env), weight * dt, out=self.step_values[i])
        if self.void is not None:
            self.step_values.masked_fill_(self.void[None, :], 0.0)
        self.reward_buf.zero_()
        for i in range(len(self.terms)):
            self.reward_buf += self.step_values[i]
        self.episode_sums += self.step_values
        return self.reward_buf

    def reset(self, env_mask: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per-world episode sum of each term per second of episode (the env averages
        it over the worlds in ``env_mask``), then clears those worlds."""
        denom = self.env.max_episode_length_s
        logs = {
            f"Episode_Reward/{t.name}": self.episode_sums[i] / denom
            for i, t in enumerate(self.terms)
        }
        self.episode_sums.masked_fill_(env_mask[None, :], 0.0)
        for t in self.terms:
            t.reset(env_mask)
        return logs
