"""Termination terms, kept apart from time-outs (which PPO bootstraps)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from contactmimic.managers.base import ResolvedTerm
from contactmimic.managers.term_cfg import TerminationTermCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


class TerminationManager:
    def __init__(self, terms: dict[str, TerminationTermCfg], env: ManagerBasedRLEnv) -> None:
        self.env = env
        self.terms = [ResolvedTerm(n, t, env) for n, t in terms.items()]
        n = env.num_envs
        self.terminated = torch.zeros(n, dtype=torch.bool, device=env.device)
        self.time_outs = torch.zeros(n, dtype=torch.bool, device=env.device)
        self.term_dones = torch.zeros(len(self.terms), n, dtype=torch.bool, device=env.device)

    def compute(self) -> torch.Tensor:
        self.terminated.zero_()
        self.time_outs.zero_()
        for i, term in enumerate(self.terms):
            value = term(self.env).bool()
            self.term_dones[i] = value
            if term.cfg.time_out:
                self.time_outs |= value
            else:
                self.terminated |= value
        return self.terminated | self.time_outs

    def reset(self, env_mask: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per world, 1.0 where this term ended the episode (averaged by the env)."""
        logs = {
            f"Episode_Termination/{t.name}": self.term_dones[i].float()
            for i, t in enumerate(self.terms)
        }
        for t in self.terms:
            t.reset(env_mask)
        return logs
