"""Configuration of a manager-based RL environment."""

from __future__ import annotations

from dataclasses import dataclass, field

from contactmimic.errors import ContactMimicError
from contactmimic.managers.term_cfg import (
    ActionTermCfg,
    CommandTermCfg,
    EventTermCfg,
    ObservationGroupCfg,
    RewardTermCfg,
    TerminationTermCfg,
)
from contactmimic.sim.robot import RobotCfg
from contactmimic.sim.scene import NO_ROBOT, SceneCfg
from contactmimic.sim.simulator import SimCfg

__all__ = ["CPU_NUM_ENVS", "EnvCfg", "ManagerClassesCfg", "RobotCfg"]

CPU_NUM_ENVS = 8
"""The most worlds a training run on the CPU takes from ``EnvCfg.num_envs`` (``cm-train
--num-envs`` asks for more)."""


@dataclass
class ManagerClassesCfg:
    """The manager classes an env builds (subclass one to change how its terms combine,
    e.g. a reward manager that reweights terms by contact phase). Each is called as
    ``cls(terms_cfg, env)``."""

    actions: type = field(default_factory=lambda: _manager("action_manager", "ActionManager"))
    commands: type = field(default_factory=lambda: _manager("command_manager", "CommandManager"))
    terminations: type = field(
        default_factory=lambda: _manager("termination_manager", "TerminationManager"))
    rewards: type = field(default_factory=lambda: _manager("reward_manager", "RewardManager"))
    events: type = field(default_factory=lambda: _manager("event_manager", "EventManager"))
    observations: type = field(
        default_factory=lambda: _manager("observation_manager", "ObservationManager"))


def _manager(module: str, name: str) -> type:
    import importlib

    return getattr(importlib.import_module(f"contactmimic.managers.{module}"), name)


@dataclass
class EnvCfg:
    scene: SceneCfg = field(default_factory=SceneCfg)
    """The robot (``scene.robot``), the named objects (``scene.objects``) and the contact
    sensors (``scene.sensors``)."""
    sim: SimCfg = field(default_factory=SimCfg)
    num_envs: int = 4096
    """Parallel worlds (a recipe may set its own). ``cm-train --num-envs`` overrides it, and
    ``--resume`` takes the run's recorded count; on the CPU cm-train runs at most
    ``CPU_NUM_ENVS`` unless the flag asks (``worlds_on``). The env builds this many when
    ``TaskSpec.make_env`` is given no count; play, eval and the on/off check give theirs."""
    episode_length_s: float = 10.0
    observations: dict[str, ObservationGroupCfg] = field(default_factory=dict)
    actions: dict[str, ActionTermCfg] = field(default_factory=dict)
    commands: dict[str, CommandTermCfg] = field(default_factory=dict)
    rewards: dict[str, RewardTermCfg] = field(default_factory=dict)
    terminations: dict[str, TerminationTermCfg] = field(default_factory=dict)
    events: dict[str, EventTermCfg] = field(default_factory=dict)
    log_interval_steps: int = 24
    """Episode statistics are averaged over this many steps (one PPO rollout) and emitted
    once in ``extras['log']``."""
    seed: int = 0
    managers: ManagerClassesCfg = field(default_factory=ManagerClassesCfg)
    """Which manager classes the env builds (defaults: the library's)."""
    capture_step_graph: bool = True
    """On CUDA, replay the whole env step as one CUDA graph (after 3 eager steps); a step
    that cannot be captured runs eagerly, with a one-line warning naming why. False: the
    eager step (only the physics substeps as graphs). No effect on the CPU."""

    def worlds_on(self, device: str) -> int:
        """The worlds a training run takes on ``device`` when no count is asked for:
        ``num_envs`` on a card, at most ``CPU_NUM_ENVS`` of them on the CPU."""
        return self.num_envs if device.startswith("cuda") else min(self.num_envs, CPU_NUM_ENVS)

    @property
    def robot(self) -> RobotCfg:
        """The scene's robot (``scene.robot``)."""
        if self.scene.robot is None:
            raise ContactMimicError(NO_ROBOT)
        return self.scene.robot

