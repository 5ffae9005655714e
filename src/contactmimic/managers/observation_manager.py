"""Observation groups: per-term noise, clip and scale, concatenated per group."""

from __future__ import annotations

import inspect
import math
from typing import TYPE_CHECKING

import torch
from tensordict import TensorDict

from contactmimic.managers.base import ResolvedTerm
from contactmimic.managers.term_cfg import ObservationGroupCfg, ObservationTermCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


class ObservationManager:
    def __init__(self, groups: dict[str, ObservationGroupCfg], env: ManagerBasedRLEnv) -> None:
        self.env = env
        self.groups = groups
        self.terms: dict[str, list[ResolvedTerm[ObservationTermCfg]]] = {
            g: [ResolvedTerm(f"{g}/{n}", t, env) for n, t in cfg.terms.items()]
            for g, cfg in groups.items()
        }
        self.layout: dict[str, list[tuple[str, int]]] = {}
        self._column_cache: dict[str, dict[str, torch.Tensor | None]] = {}

    def _raw(self, term: ResolvedTerm[ObservationTermCfg],
             memo: dict[tuple[object, str], torch.Tensor] | None) -> torch.Tensor:
        """A term's value; plain-function terms with equal parameters are computed once per
        ``compute`` (the critic repeats most actor terms)."""
        key: tuple[object, str] | None = None
        if memo is not None and not inspect.isclass(term.cfg.func):
            key = (term.cfg.func, repr(sorted(term.cfg.params.items())))
            if key in memo:
                return memo[key]
        value = term(self.env).reshape(self.env.num_envs, -1).float()
        if key is not None and memo is not None:
            memo[key] = value
        return value

    def _columns(self, group: str, widths: list[int]) -> dict[str, torch.Tensor | None]:
        """Per-column noise range, clip range and scale of a group (built once)."""
        cols = self._column_cache.get(group)
        if cols is not None:
            return cols
        dev = self.env.device
        lo, hi, cmin, cmax, scale = [], [], [], [], []
        for term, w in zip(self.terms[group], widths, strict=True):
            t = term.cfg
            lo += [t.noise.low if t.noise else 0.0] * w
            hi += [t.noise.high if t.noise else 0.0] * w
            cmin += [t.clip[0] if t.clip else -math.inf] * w
            cmax += [t.clip[1] if t.clip else math.inf] * w
            scale += [t.scale if t.scale is not None else 1.0] * w
        terms = [t.cfg for t in self.terms[group]]
        cols = {
            "noise_lo": torch.tensor(lo, device=dev) if any(t.noise for t in terms) else None,
            "noise_hi": torch.tensor(hi, device=dev),
            "clip_min": torch.tensor(cmin, device=dev) if any(t.clip for t in terms) else None,
            "clip_max": torch.tensor(cmax, device=dev),
            "scale": torch.tensor(scale, device=dev)
            if any(t.scale is not None for t in terms)
            else None,
        }
        self._column_cache[group] = cols
        return cols

    def compute_group(
        self, group: str, memo: dict[tuple[object, str], torch.Tensor] | None = None
    ) -> torch.Tensor:
        """Terms concatenated in config order, then noise -> clip -> scale per column."""
        parts = [self._raw(t, memo) for t in self.terms[group]]
        value = torch.cat(parts, dim=-1)
        cols = self._columns(group, [p.shape[1] for p in parts])
        lo, hi = cols["noise_lo"], cols["noise_hi"]
        if self.groups[group].enable_corruption and lo is not None and hi is not None:
            value = value + lo + torch.rand_like(value) * (hi - lo)
        cmin, cmax = cols["clip_min"], cols["clip_max"]
        if cmin is not None and cmax is not None:
            value = torch.maximum(torch.minimum(value, cmax), cmin)
        scale = cols["scale"]
        if scale is not None:
            value = value * scale
        return value

    def compute(self) -> TensorDict:
        memo: dict[tuple[object, str], torch.Tensor] = {}
        out = {g: self.compute_group(g, memo) for g in self.groups}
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
