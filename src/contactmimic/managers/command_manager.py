"""Command terms: stateful generators of what the policy should do (e.g. a motion clip)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeVar, cast

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.term_cfg import CommandTermCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


class CommandTerm:
    """Base class: subclasses implement ``command``, ``_resample(env_mask)`` and
    ``_update()``; ``metrics`` holds per-world tensors averaged into the episode log.
    Resets take a boolean world mask, so nothing waits on the host.

    In an env step a term sees: ``refresh_state()`` once the physics has run (the robot
    moved, the command has not: rewards and terminations then score the command the policy
    was given), ``compute(dt)`` after the rewards (the command advances), ``reset`` for the
    worlds that ended, and ``post_reset()`` once every state write is in the simulator
    (what the next observation reads)."""

    def __init__(self, cfg: CommandTermCfg, env: ManagerBasedRLEnv) -> None:
        self.cfg = cfg
        self.env = env
        self.num_envs = env.num_envs
        self.device = env.device
        self.metrics: dict[str, torch.Tensor] = {}
        self.metrics_set_by_resample: set[str] = set()
        """The metrics ``_resample`` writes for every world, masked or not: a reset logs
        them but does not zero them first (the write replaces them)."""

    @property
    def command(self) -> torch.Tensor:
        raise NotImplementedError

    def reset(self, env_mask: torch.Tensor) -> dict[str, torch.Tensor]:
        logs = _copies(self.metrics)
        for name, v in self.metrics.items():
            if name not in self.metrics_set_by_resample:
                v.masked_fill_(env_mask, 0.0)
        self._resample(env_mask)
        return logs

    def compute(self, dt: float) -> None:
        self._update()

    def refresh_state(self) -> None:
        """Called after the physics, before terminations and rewards."""

    def post_reset(self) -> None:
        """Called once the reset states are in the simulator and kinematics is fresh."""

    def window_logs(self) -> dict[str, torch.Tensor]:
        """Values of the last log window (one rollout) as a whole, not per episode, e.g.
        the share of each kind of episode started in it; the env logs them under the
        names given (on device: no host sync)."""
        return {}

    def _resample(self, env_mask: torch.Tensor) -> None:
        raise NotImplementedError

    def _update(self) -> None:
        raise NotImplementedError

    def sampling_state(self) -> dict[str, torch.Tensor]:
        """What the term's sampling learns while training (e.g. failure counts per clip
        bin), by name: the live tensors, which checkpoints copy and a resumed run restores
        (``load_sampling_state``). Empty by default."""
        return {}

    def load_sampling_state(self, state: Mapping[str, torch.Tensor]) -> None:
        """Copy ``state`` into the tensors of ``sampling_state``: each one of the same name
        and shape (one of another shape, e.g. saved with another clip, is left as it
        is)."""
        for name, current in self.sampling_state().items():
            saved = state.get(name)
            if saved is not None and saved.shape == current.shape:
                current.copy_(saved.to(current.device))

    def run_record(self, earlier: Mapping[str, Any]) -> dict[str, Any]:
        """Entries the term adds to the run's ``run.json`` when a training piece ends
        (e.g. the kinds of episode it started), given the resumed run's record
        (``earlier``; empty for a new run). Empty by default."""
        return {}


def _copies(metrics: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Copies of the metrics, in one stacked copy where they are alike (N,) tensors."""
    values = list(metrics.values())
    if len(values) < 2 or any(v.shape != values[0].shape or v.dtype != values[0].dtype
                              for v in values):
        return {k: v.clone() for k, v in metrics.items()}
    return dict(zip(metrics, torch.stack(values).unbind(0), strict=True))


TermT = TypeVar("TermT", bound=CommandTerm)
T = TypeVar("T")


class CommandManager:
    def __init__(self, terms: dict[str, CommandTermCfg], env: ManagerBasedRLEnv) -> None:
        for cfg in terms.values():
            cfg.validate()
        self.terms: dict[str, CommandTerm] = {
            name: cfg.class_type(cfg, env) for name, cfg in terms.items()
        }

    def get_term(self, name: str) -> CommandTerm:
        return self.terms[name]

    def term_of(self, name: str, kind: type[TermT]) -> TermT:
        """Term ``name``, checked to be a ``kind`` (a command term class): one
        error naming what the task has instead, for code that needs that kind of term."""
        term = self.terms.get(name)
        if not isinstance(term, kind):
            have = type(term).__name__ if term is not None else "no such term"
            raise ContactMimicError(
                f"this needs command '{name}' to be a {kind.__name__}, but the task has "
                f"{have}; use a task built on it (e.g. a ContactMimic task for contacts)")
        return term

    def find_name(self, kind: type) -> str | None:
        """The name of the one term that is a ``kind`` (a class, or a runtime-checkable
        protocol of ``command_protocols.py`` the term provides), None when no term is; two
        or more are one error naming them."""
        names = [name for name, term in self.terms.items() if isinstance(term, kind)]
        if len(names) > 1:
            raise ContactMimicError(
                f"the task has {len(names)} command terms that are a {kind.__name__} "
                f"({', '.join(names)}); this needs exactly one")
        return names[0] if names else None

    def find_optional(self, kind: type[T]) -> T | None:
        """The one term that is a ``kind`` (``find_name``), None when no term is."""
        name = self.find_name(kind)
        return None if name is None else cast(T, self.terms[name])

    def find(self, kind: type[T]) -> T:
        """The one term that is a ``kind`` (``find_name``): one error naming the task's
        command terms when none is."""
        term = self.find_optional(kind)
        if term is None:
            have = ", ".join(f"{n} ({type(t).__name__})" for n, t in self.terms.items())
            raise ContactMimicError(
                f"this needs a command term that is a {kind.__name__}, but the task's command "
                f"terms are {have or 'none'}; use a task built on one (e.g. a ContactMimic "
                "task for contacts)")
        return term

    def get_command(self, name: str) -> torch.Tensor:
        return self.terms[name].command

    def compute(self, dt: float) -> None:
        for term in self.terms.values():
            term.compute(dt)

    def refresh_state(self) -> None:
        for term in self.terms.values():
            term.refresh_state()

    def post_reset(self) -> None:
        for term in self.terms.values():
            term.post_reset()

    def reset(self, env_mask: torch.Tensor) -> dict[str, torch.Tensor]:
        logs: dict[str, torch.Tensor] = {}
        for name, term in self.terms.items():
            for k, v in term.reset(env_mask).items():
                logs[f"Metrics/{name}/{k}"] = v
        return logs

    def window_logs(self) -> dict[str, torch.Tensor]:
        logs: dict[str, torch.Tensor] = {}
        for term in self.terms.values():
            logs.update(term.window_logs())
        return logs

    def sampling_state(self) -> dict[str, dict[str, torch.Tensor]]:
        """Each term's ``sampling_state`` that is not empty, by term name."""
        states = {name: term.sampling_state() for name, term in self.terms.items()}
        return {name: state for name, state in states.items() if state}

    def load_sampling_state(self, states: Mapping[str, Mapping[str, torch.Tensor]]) -> None:
        """Restore the terms' ``sampling_state`` (terms the task lacks are skipped)."""
        for name, state in states.items():
            term = self.terms.get(name)
            if term is not None:
                term.load_sampling_state(state)

    def run_record(self, earlier: Mapping[str, Any]) -> dict[str, Any]:
        """The terms' ``run_record`` entries together; two terms giving one key is an
        error."""
        record: dict[str, Any] = {}
        for name, term in self.terms.items():
            entries = term.run_record(earlier)
            taken = sorted(set(entries) & set(record))
            if taken:
                raise ContactMimicError(
                    f"command '{name}' records run.json key(s) {taken} another command "
                    "records too; give each command its own keys")
            record.update(entries)
        return record
