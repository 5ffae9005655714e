"""Events: at start-up (model randomisation), at reset (state init), or at intervals
(pushes). Event functions are ``f(env, env_mask, **params)`` where ``env_mask`` is a
boolean (num_envs,) tensor of the worlds to act on; they write with masks, so no event
needs the host to know how many worlds fired.

An event that writes model fields (masses, frictions, ...) declares them, with
``@model_fields(...)`` on its function or ``EventTermCfg.model_fields``; the env gives
exactly those fields one copy per world (``event_model_fields``), and a term that takes an
undeclared field through ``Simulator.model_field`` raises one error naming it (start-up and
reset events run while the env is built, so there)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

import mujoco
import numpy as np
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.term_cfg import EventTermCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

F = TypeVar("F", bound=Callable[..., Any])


def model_fields(*names: str) -> Callable[[F], F]:
    """Declare the model fields an event function writes (decorator)."""

    def declare(func: F) -> F:
        func.__dict__["model_fields"] = tuple(names)  # a function's attribute
        return func

    return declare


def declared_model_fields(cfg: EventTermCfg) -> tuple[str, ...]:
    """The model fields an event term writes: its config's, else its function's."""
    if cfg.model_fields is not None:
        return tuple(cfg.model_fields)
    return tuple(getattr(cfg.func, "model_fields", ()))


def event_model_fields(terms: dict[str, EventTermCfg], mjm: mujoco.MjModel) -> tuple[str, ...]:
    """Every model field the events declare, in order of first declaration (the fields the
    simulator keeps per world); a name that is no ``MjModel`` field is one error."""
    out: list[str] = []
    for name, cfg in terms.items():
        for f in declared_model_fields(cfg):
            if not isinstance(getattr(mjm, f, None), np.ndarray):
                raise ContactMimicError(
                    f"event '{name}' declares model field '{f}', which the MuJoCo model does "
                    "not have; use an MjModel array name such as 'body_mass' or 'geom_friction'")
            if f not in out:
                out.append(f)
    return tuple(out)


class EventManager:
    def __init__(self, terms: dict[str, EventTermCfg], env: ManagerBasedRLEnv) -> None:
        self.env = env
        self._writes = {name: declared_model_fields(cfg) for name, cfg in terms.items()}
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
        self.draws = torch.zeros(n, dtype=torch.long, device=env.device)
        """Per world: its resets so far (the draws of each ``reset`` event)."""
        self.time_left = {
            name: torch.zeros(n, device=env.device) for name, _ in self.by_mode["interval"]
        }
        everyone = torch.ones(n, dtype=torch.bool, device=env.device)
        for name, cfg in self.by_mode["interval"]:
            self._draw_interval(name, cfg, everyone)

    def _draw_interval(self, name: str, cfg: EventTermCfg, env_mask: torch.Tensor) -> None:
        assert cfg.interval_range_s is not None  # checked when the manager is built
        lo, hi = cfg.interval_range_s
        drawn = torch.rand(self.env.num_envs, device=self.env.device) * (hi - lo) + lo
        torch.where(env_mask, drawn, self.time_left[name], out=self.time_left[name])

    def apply(self, mode: str, env_mask: torch.Tensor | None = None, dt: float = 0.0) -> None:
        if mode == "interval":
            for name, cfg in self.by_mode["interval"]:
                self.time_left[name] -= dt
                fire = self.time_left[name] <= 0.0
                self._call(name, cfg, fire)
                self._draw_interval(name, cfg, fire)
            return
        mask = (
            env_mask
            if env_mask is not None
            else torch.ones(self.env.num_envs, dtype=torch.bool, device=self.env.device)
        )
        for name, cfg in self.by_mode[mode]:
            self._call(name, cfg, mask)

    def _call(self, name: str, cfg: EventTermCfg, env_mask: torch.Tensor) -> None:
        sim = getattr(self.env, "sim", None)
        if sim is None:  # an env without a simulator (manager tests) has no model fields
            cfg.func(self.env, env_mask, **cfg.params)
            return
        with sim.model_writes.declared(f"event '{name}'", self._writes[name]):
            cfg.func(self.env, env_mask, **cfg.params)

    def run_record(self) -> dict[str, Any]:
        """``randomization``: each event term that writes model fields, when it draws
        (``startup``: once per world; ``reset``: at each episode start) and its ranges (the
        term's parameters), and how many draws each world had so far (its resets)."""
        terms = {}
        for mode in ("startup", "reset"):
            for name, cfg in self.by_mode[mode]:
                if not self._writes[name]:
                    continue
                ranges = {k: list(v) for k, v in cfg.params.items()
                          if isinstance(v, tuple | list) and len(v) == 2
                          and all(isinstance(x, int | float) for x in v)}
                terms[name] = {"mode": mode, "fields": list(self._writes[name]), **ranges}
        draws = self.draws.float()
        return {"randomization": {
            "terms": terms,
            "draws_per_world": {"mean": round(float(draws.mean()), 2),
                                "min": int(draws.min()), "max": int(draws.max())}}}

    def reset(self, env_mask: torch.Tensor) -> None:
        self.draws.add_(env_mask.long())
        for name, cfg in self.by_mode["interval"]:
            self._draw_interval(name, cfg, env_mask)
