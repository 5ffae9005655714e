"""Events: at start-up (model randomisation), at reset (state init), or at intervals
(pushes). Event functions are ``f(env, env_mask, **params)`` where ``env_mask`` is a
boolean (num_envs,) tensor of the worlds to act on; they write with masks, so no event
needs the host to know how many worlds fired."""

from __future__ import annotations

from typing import Any

import torch

from contactmimic.managers.term_cfg import EventTermCfg


class EventManager:
    def __init__(self, terms: dict[str, EventTermCfg], env: Any) -> None:
        self.env = env
        self.by_mode: dict[str, list[tuple[str, EventTermCfg]]] = {
            "startup": [],
            "reset": [],
            "interval": [],
        }
        for name, cfg in terms.items():
            if cfg.mode == "interval" and cfg.interval_range_s is None:
                raise ValueError(f"event '{name}': mode 'interval' needs interval_range_s")
            self.by_mode[cfg.mode].append((name, cfg))
        n = env.num_envs
        self.time_left = {
            name: torch.zeros(n, device=env.device) for name, _ in self.by_mode["interval"]
        }
        everyone = torch.ones(n, dtype=torch.bool, device=env.device)
        for name, cfg in self.by_mode["interval"]:
            self._draw_interval(name, cfg, everyone)

    def _draw_interval(self, name: str, cfg: EventTermCfg, env_mask: torch.Tensor) -> None:
        lo, hi = cfg.interval_range_s  # type: ignore[misc]
        drawn = torch.rand(self.env.num_envs, device=self.env.device) * (hi - lo) + lo
        self.time_left[name].copy_(torch.where(env_mask, drawn, self.time_left[name]))

    def apply(self, mode: str, env_mask: torch.Tensor | None = None, dt: float = 0.0) -> None:
        if mode == "interval":
            for name, cfg in self.by_mode["interval"]:
                self.time_left[name] -= dt
                fire = self.time_left[name] <= 0.0
                cfg.func(self.env, fire, **cfg.params)
                self._draw_interval(name, cfg, fire)
            return
        mask = (
            env_mask
            if env_mask is not None
            else torch.ones(self.env.num_envs, dtype=torch.bool, device=self.env.device)
        )
        for _, cfg in self.by_mode[mode]:
            cfg.func(self.env, mask, **cfg.params)

    def reset(self, env_mask: torch.Tensor) -> None:
        for name, cfg in self.by_mode["interval"]:
            self._draw_interval(name, cfg, env_mask)
