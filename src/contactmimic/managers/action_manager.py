"""Action terms: map the policy output to actuator commands."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.term_cfg import ActionTermCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


class ActionTerm:
    """Base of an action term: built once as ``cls(cfg, env)``; each step ``process`` takes
    its ``dim`` columns of the policy's action and ``apply`` sends them to the robot;
    ``reset(env_mask)`` clears the worlds whose episode ended."""

    dim: int
    """How many action entries the term takes."""

    def __init__(self, cfg: ActionTermCfg, env: ManagerBasedRLEnv) -> None:
        self.cfg = cfg
        self.env = env

    def process(self, actions: torch.Tensor) -> None:
        raise NotImplementedError

    def apply(self) -> None:
        raise NotImplementedError

    def reset(self, env_mask: torch.Tensor) -> None:
        """Clear the state of the worlds in ``env_mask`` (nothing by default)."""


class JointPositionAction(ActionTerm):
    """target_j = offset_j + scale_j * a_j, sent to the position servos."""

    def __init__(self, cfg: JointPositionActionCfg, env: ManagerBasedRLEnv) -> None:
        super().__init__(cfg, env)
        self.cfg: JointPositionActionCfg = cfg
        robot = env.robot
        names = list(cfg.joint_names)
        scale, offset = cfg.scale, cfg.offset
        if names != list(robot.joint_names):
            raise ContactMimicError("JointPositionAction: joint_names must match the robot order")
        dev = env.device
        self.dim = len(names)
        self.scale = torch.as_tensor(scale, device=dev, dtype=torch.float32).expand(self.dim)
        if offset is not None:
            self.offset = torch.as_tensor(offset, device=dev, dtype=torch.float32)
        elif cfg.use_default_offset:
            # (N, dim) view, not a copy: per-world changes of env.default_joint_pos (the
            # start-up calibration-offset event) reach the servo targets.
            self.offset = env.default_joint_pos
        else:
            self.offset = torch.zeros(self.dim, device=dev)
        self.raw = torch.zeros(env.num_envs, self.dim, device=dev)
        self.processed = torch.zeros_like(self.raw)

    def process(self, actions: torch.Tensor) -> None:
        self.raw[:] = actions
        self.processed[:] = self.offset + self.scale * actions

    def apply(self) -> None:
        self.env.robot.set_joint_targets(self.processed)

    def reset(self, env_mask: torch.Tensor) -> None:
        self.raw.masked_fill_(env_mask[:, None], 0.0)


@dataclass(kw_only=True)
class JointPositionActionCfg(ActionTermCfg):
    """``JointPositionAction``: ``target = offset + scale * action`` per joint."""

    class_type: type[ActionTerm] = JointPositionAction
    joint_names: Sequence[str]
    """In the robot's joint order."""
    scale: Sequence[float] | float
    """Per joint, or one for all."""
    offset: Sequence[float] | None = None
    """Per joint; None: the env's default joint positions (``use_default_offset``) or 0."""
    use_default_offset: bool = True

    def validate(self) -> None:
        n = len(self.joint_names)
        if not isinstance(self.scale, int | float) and len(self.scale) != n:
            raise ContactMimicError(
                f"JointPositionActionCfg.scale has {len(self.scale)} values for {n} joints; "
                "give one per joint or a single number")
        if self.offset is not None and len(self.offset) != n:
            raise ContactMimicError(
                f"JointPositionActionCfg.offset has {len(self.offset)} values for {n} joints")


class ActionManager:
    def __init__(self, terms: dict[str, ActionTermCfg], env: ManagerBasedRLEnv) -> None:
        for cfg in terms.values():
            cfg.validate()
        self.terms = {n: cfg.class_type(cfg, env) for n, cfg in terms.items()}
        self.total_dim = sum(t.dim for t in self.terms.values())
        self.action = torch.zeros(env.num_envs, self.total_dim, device=env.device)
        self.prev_action = torch.zeros_like(self.action)

    def process(self, actions: torch.Tensor) -> None:
        if actions.shape[-1] != self.total_dim:
            raise ContactMimicError(
                f"action has {actions.shape[-1]} entries, the task expects {self.total_dim}"
            )
        self.prev_action[:] = self.action
        self.action[:] = actions
        i = 0
        for term in self.terms.values():
            term.process(actions[:, i : i + term.dim])
            i += term.dim

    def apply(self) -> None:
        for term in self.terms.values():
            term.apply()

    def reset(self, env_mask: torch.Tensor) -> None:
        self.action.masked_fill_(env_mask[:, None], 0.0)
        self.prev_action.masked_fill_(env_mask[:, None], 0.0)
        for term in self.terms.values():
            term.reset(env_mask)
