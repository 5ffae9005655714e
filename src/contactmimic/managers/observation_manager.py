"""Observation groups: per-term noise, clip and scale, concatenated per group."""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict

from contactmimic.managers.base import ResolvedTerm
from contactmimic.managers.term_cfg import ObservationGroupCfg


class ObservationManager:
    def __init__(self, groups: dict[str, ObservationGroupCfg], env: Any) -> None:
        self.env = env
        self.groups = groups
        self.terms: dict[str, list[ResolvedTerm]] = {
            g: [ResolvedTerm(f"{g}/{n}", t, env) for n, t in cfg.terms.items()]
            for g, cfg in groups.items()
        }
        self.layout: dict[str, list[tuple[str, int]]] = {}

    def compute_group(self, group: str) -> torch.Tensor:
        cfg = self.groups[group]
        parts = []
        for term in self.terms[group]:
            tcfg = term.cfg
            value = term(self.env).reshape(self.env.num_envs, -1).float()
            if cfg.enable_corruption and tcfg.noise is not None:
                noise = torch.rand_like(value) * (tcfg.noise.high - tcfg.noise.low)
                value = value + noise + tcfg.noise.low
            if tcfg.clip is not None:
                value = value.clamp(*tcfg.clip)
            if tcfg.scale is not None:
                value = value * tcfg.scale
            parts.append(value)
        return torch.cat(parts, dim=-1)

    def compute(self) -> TensorDict:
        out = {g: self.compute_group(g) for g in self.groups}
        return TensorDict(out, batch_size=[self.env.num_envs], device=self.env.device)

    def describe(self) -> dict[str, list[tuple[str, int]]]:
        """(term name, width) per group: the observation layout (exported with policies)."""
        if not self.layout:
            for g in self.groups:
                self.layout[g] = [
                    (
                        t.name.split("/", 1)[1],
                        int(t(self.env).reshape(self.env.num_envs, -1).shape[1]),
                    )
                    for t in self.terms[g]
                ]
        return self.layout

    def reset(self, env_mask: torch.Tensor) -> None:
        for terms in self.terms.values():
            for t in terms:
                t.reset(env_mask)
