"""Manager-based RL environment implementing rsl-rl's ``VecEnv`` on mujoco-warp.

One ``step``: actions -> servos -> ``decimation`` physics substeps -> commands advance ->
terminations -> rewards -> masked auto-reset -> interval events -> observations. Resets
work on boolean world masks, so the step never waits on the host.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.managers.action_manager import ActionManager
from contactmimic.managers.command_manager import CommandManager
from contactmimic.managers.event_manager import EventManager
from contactmimic.managers.observation_manager import ObservationManager
from contactmimic.managers.reward_manager import RewardManager
from contactmimic.managers.termination_manager import TerminationManager
from contactmimic.sim.contact_sensors import ContactSensorView, contact_sensor_editor
from contactmimic.sim.robot import RobotView
from contactmimic.sim.scene import compile_scene
from contactmimic.sim.simulator import Simulator, resolve_device


class ManagerBasedRLEnv(VecEnv):
    def __init__(self, cfg: EnvCfg, num_envs: int, device: str | None = None) -> None:
        self.cfg = cfg
        self.num_envs = num_envs
        self.device = resolve_device(device)
        torch.manual_seed(cfg.seed)

        scene_cfg = cfg.scene
        if cfg.contact_pairs:
            scene_cfg = dataclasses.replace(
                scene_cfg, editors=(*scene_cfg.editors, contact_sensor_editor(cfg.contact_pairs))
            )
        self.mj_model = compile_scene(scene_cfg)
        cfg.sim.decimation = max(1, cfg.sim.decimation)
        self.sim = Simulator(self.mj_model, num_envs, self.device, cfg.sim)
        self.robot = RobotView(self.sim, cfg.robot.joint_names, cfg.robot.root_body)
        self.contacts = ContactSensorView(self.mj_model, self.sim.sensordata, cfg.contact_pairs)
        self.step_dt = self.sim.control_dt
        self.max_episode_length_s = cfg.episode_length_s
        self.max_episode_length = round(cfg.episode_length_s / self.step_dt)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        self.common_step_counter = 0

        dev = self.device
        self.default_joint_pos = torch.tensor(cfg.robot.default_joint_pos, device=dev).repeat(
            num_envs, 1
        )
        lim = self.robot.joint_limits
        mid, half = lim.mean(dim=1), 0.5 * (lim[:, 1] - lim[:, 0])
        f = cfg.robot.soft_joint_limit_factor
        self.soft_joint_limits = torch.stack((mid - f * half, mid + f * half), dim=1)

        self.action_manager = ActionManager(cfg.actions, self)
        self.num_actions = self.action_manager.total_dim
        self.command_manager = CommandManager(cfg.commands, self)
        self.termination_manager = TerminationManager(cfg.terminations, self)
        self.reward_manager = RewardManager(cfg.rewards, self)
        self.event_manager = EventManager(cfg.events, self)
        self.observation_manager = ObservationManager(cfg.observations, self)

        self._log_sums: dict[str, torch.Tensor] = {}
        self._log_last: dict[str, torch.Tensor] = {}
        self._log_count = torch.zeros((), device=dev)
        self._steps_in_log_window = 0

        self.event_manager.apply("startup")
        everyone = torch.ones(num_envs, dtype=torch.bool, device=dev)
        self._reset(everyone, log=False)
        self.obs_buf = self.observation_manager.compute()

    # ----------------------------------------------------------------- VecEnv
    def get_observations(self) -> TensorDict:
        return self.obs_buf

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        self.action_manager.process(actions.to(self.device))
        self.action_manager.apply()
        self.sim.step()
        self.episode_length_buf += 1
        self.common_step_counter += 1

        self.command_manager.compute(self.step_dt)
        dones = self.termination_manager.compute()
        rewards = self.reward_manager.compute(self.step_dt).clone()
        time_outs = self.termination_manager.time_outs.clone()
        self._reset(dones)
        self.event_manager.apply("interval", dt=self.step_dt)
        self.obs_buf = self.observation_manager.compute()

        extras: dict[str, Any] = {"time_outs": time_outs}
        self._steps_in_log_window += 1
        if self._steps_in_log_window >= self.cfg.log_interval_steps:
            extras["log"] = self._flush_logs()
        return self.obs_buf, rewards, dones.clone(), extras

    def reset(self) -> TensorDict:
        """Reset every world (rsl-rl does not need it; tools and tests do)."""
        self._reset(torch.ones(self.num_envs, dtype=torch.bool, device=self.device), log=False)
        self.obs_buf = self.observation_manager.compute()
        return self.obs_buf

    # ----------------------------------------------------------------- resets
    def _reset(self, env_mask: torch.Tensor, log: bool = True) -> None:
        logs: dict[str, torch.Tensor] = {}
        self.event_manager.apply("reset", env_mask)
        logs.update(self.reward_manager.reset(env_mask))
        logs.update(self.termination_manager.reset(env_mask))
        self.action_manager.reset(env_mask)
        self.observation_manager.reset(env_mask)
        self.event_manager.reset(env_mask)
        logs.update(self.command_manager.reset(env_mask))  # writes the initial states
        logs["Episode/length_s"] = self.episode_length_buf.float() * self.step_dt
        self.sim.clear_warmstart(env_mask)
        self.sim.forward_kinematics()
        self.command_manager.post_reset()
        self.episode_length_buf.masked_fill_(env_mask, 0)
        if log:
            w = env_mask.float()
            for k, v in logs.items():
                s = (v.float() * w).sum()
                self._log_sums[k] = self._log_sums[k] + s if k in self._log_sums else s
            self._log_count = self._log_count + w.sum()

    def _flush_logs(self) -> dict[str, torch.Tensor]:
        """Means over the episodes that ended in the window; where none ended, the last
        window's values are repeated (kept on device: no host sync)."""
        out = {}
        has = self._log_count > 0
        for k, s in self._log_sums.items():
            mean = s / self._log_count.clamp(min=1.0)
            last = self._log_last.get(k, torch.zeros_like(mean))
            out[k] = torch.where(has, mean, last)
            self._log_last[k] = out[k]
        self._log_sums = {}
        self._log_count = torch.zeros((), device=self.device)
        self._steps_in_log_window = 0
        return out

    def close(self) -> None:
        pass
