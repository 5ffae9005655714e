"""Dataclass configs of manager terms.

A term is a plain function ``f(env, **params) -> Tensor``. A term that needs state may be
a class (``managers.base.ManagerTermBase``): it is built once as ``cls(cfg, env)`` and then
called like the function; its ``reset(env_mask)`` runs when episodes end.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from contactmimic.managers.action_manager import ActionTerm
    from contactmimic.managers.command_manager import CommandTerm


@dataclass
class TermCfg:
    func: Callable[..., Any]
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class UniformNoiseCfg:
    """Additive noise drawn uniformly from [low, high] per element."""

    low: float
    high: float


@dataclass
class ObservationTermCfg(TermCfg):
    noise: UniformNoiseCfg | None = None
    clip: tuple[float, float] | None = None
    scale: float | None = None


@dataclass
class ObservationGroupCfg:
    terms: dict[str, ObservationTermCfg]
    enable_corruption: bool = True
    """Apply the terms' noise (actor: yes; privileged critic: no)."""


@dataclass
class RewardTermCfg(TermCfg):
    weight: float = 1.0


@dataclass
class TerminationTermCfg(TermCfg):
    time_out: bool = False
    """A time-out truncates the episode (bootstrapped by PPO) instead of terminating it."""


EventMode = Literal["startup", "reset", "interval"]
"""When an event fires: once while the env is built, at every reset of a world (each
episode start, the env's first reset included), or at drawn intervals."""


@dataclass
class EventTermCfg(TermCfg):
    mode: EventMode = "reset"
    interval_range_s: tuple[float, float] | None = None
    """For mode 'interval': seconds between firings, drawn per world after each firing."""
    model_fields: tuple[str, ...] | None = None
    """The model fields (``MjModel`` names, e.g. ``'body_mass'``) the term writes; None:
    those its function declares (``@model_fields``). The env gives each one copy per world."""


@dataclass(kw_only=True)
class CommandTermCfg:
    """Base of a command term's typed config: the manager builds ``class_type(cfg, env)``.
    A term's config subclasses it with its own fields and its class as the default
    ``class_type`` (``tasks/tracking/mdp/motion_command.py::MotionCommandCfg``);
    ``validate`` runs at build and names the first bad field."""

    class_type: type[CommandTerm]

    def validate(self) -> None:
        """Raise ``ContactMimicError`` naming a field whose value cannot work."""


@dataclass(kw_only=True)
class ActionTermCfg:
    """Base of an action term's typed config, built as ``class_type(cfg, env)``
    (``managers/action_manager.py::JointPositionActionCfg``)."""

    class_type: type[ActionTerm]

    def validate(self) -> None:
        """Raise ``ContactMimicError`` naming a field whose value cannot work."""
