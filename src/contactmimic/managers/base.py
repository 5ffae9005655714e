"""Shared pieces of the managers."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.term_cfg import TermCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


class ManagerTermBase:
    """Base class of a term that keeps state between steps (Isaac Lab's argument order):
    built once as ``cls(cfg, env)``, then called each step as ``term(env, **cfg.params)``;
    ``reset(env_mask)`` clears the state of the worlds whose episode ended (a boolean mask,
    so nothing waits on the host)."""

    def __init__(self, cfg: TermCfg, env: ManagerBasedRLEnv) -> None:
        self.cfg = cfg
        self.env = env
        self.num_envs: int = env.num_envs
        self.device: str = env.device

    # Any: each term's own
    def __call__(self, env: ManagerBasedRLEnv, **params: Any) -> torch.Tensor:
        raise NotImplementedError

    def reset(self, env_mask: torch.Tensor) -> None:
        """Clear per-world state where ``env_mask`` is True (default: no state)."""


CfgT = TypeVar("CfgT", bound=TermCfg)


class ResolvedTerm(Generic[CfgT]):
    """A term ready to call: functions as they are, classes built once with (cfg, env)."""

    def __init__(self, name: str, cfg: CfgT, env: ManagerBasedRLEnv) -> None:
        self.name = name
        self.cfg = cfg
        self.impl: Callable[..., torch.Tensor]
        func: Any = cfg.func  # Any: a function or a term class
        stateful = inspect.isclass(func)  # a ManagerTermBase subclass, built once
        if stateful:
            self.impl = func(cfg, env)
        else:
            self.impl = cfg.func
            _check_params(name, cfg)

    def __call__(self, env: ManagerBasedRLEnv) -> torch.Tensor:
        return self.impl(env, **self.cfg.params)

    def reset(self, env_mask: torch.Tensor) -> None:
        reset = getattr(self.impl, "reset", None)
        if reset is not None and not inspect.isfunction(self.impl):
            reset(env_mask)


def _check_params(name: str, cfg: TermCfg) -> None:
    sig = inspect.signature(cfg.func)
    params = list(sig.parameters.values())[1:]
    accepts_kwargs = any(p.kind == p.VAR_KEYWORD for p in params)
    known = {p.name for p in params}
    unknown = [k for k in cfg.params if k not in known]
    if unknown and not accepts_kwargs:
        raise ContactMimicError(
            f"term '{name}': {cfg.func.__name__}() has no parameter(s) {unknown}; "
            f"it takes {sorted(known)}"
        )
    missing = [
        p.name
        for p in params
        if p.default is p.empty and p.kind == p.POSITIONAL_OR_KEYWORD and p.name not in cfg.params
    ]
    if missing:
        raise ContactMimicError(f"term '{name}': missing parameter(s) {missing} in its config")


def check_term_shapes(env: ManagerBasedRLEnv) -> None:
    """Evaluate every function term once at build time and check its shape: rewards and
    terminations give one value per world (N,), observation terms (N, k). A wrong shape is
    one error naming the term (class terms keep state, so they are checked when used)."""
    n = env.num_envs
    checks: list[tuple[str, ResolvedTerm[Any], bool]] = [
        ("reward", t, False) for t in env.reward_manager.terms]
    checks += [("termination", t, False) for t in env.termination_manager.terms]
    checks += [("observation", t, True) for g in env.observation_manager.terms.values()
               for t in g]
    for kind, term, per_world_vector in checks:
        if inspect.isclass(term.cfg.func):
            continue
        value = term(env)
        shape = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
        ok = isinstance(value, torch.Tensor) and (
            value.dim() >= 1 and value.shape[0] == n if per_world_vector else shape == (n,))
        if not ok:
            want = f"({n}, k)" if per_world_vector else f"({n},)"
            raise ContactMimicError(
                f"{kind} term '{term.name}' ({term.cfg.func.__name__}) returns {shape}; it must "
                f"return a tensor of shape {want}, one {'row' if per_world_vector else 'value'}"
                " per world")
