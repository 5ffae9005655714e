"""Manager-based RL environment implementing rsl-rl's ``VecEnv`` on mujoco-warp.

One ``step``: actions -> servos -> ``decimation`` physics substeps and a kinematics pass ->
terminations -> rewards (both against the command the policy was given) -> the
before-reset hooks (evaluation's, ``add_before_reset_hook``; none in training) -> commands
advance -> masked auto-reset -> interval events -> observations. Resets work on boolean
world masks, so the step never waits on the host.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable, Hashable
from typing import Any

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.errors import ContactMimicError
from contactmimic.managers.action_manager import ActionManager
from contactmimic.managers.base import check_term_shapes
from contactmimic.managers.command_manager import CommandManager
from contactmimic.managers.event_manager import EventManager, event_model_fields
from contactmimic.managers.observation_manager import ObservationManager
from contactmimic.managers.reward_manager import RewardManager
from contactmimic.managers.step_cache import StepCache
from contactmimic.managers.term_cfg import TerminationTermCfg
from contactmimic.managers.termination_manager import TerminationManager
from contactmimic.sim.contact_reduction import attach_reducer
from contactmimic.sim.entities import Scene, scene_contact_slots
from contactmimic.sim.robot import RobotView
from contactmimic.sim.scene import compile_scene
from contactmimic.sim.simulator import SimCfg, Simulator, resolve_device


class ManagerBasedRLEnv(VecEnv):
    """The manager-based env: the scene's entities, the managers built from ``cfg``, and
    rsl-rl's ``VecEnv`` interface over them."""

    cfg: EnvCfg
    device: str
    """The torch device of every buffer (``cuda:0``, ``cpu``)."""

    def __init__(self, cfg: EnvCfg, num_envs: int | None = None,
                 device: str | None = None) -> None:
        self.cfg = cfg
        self.num_envs = num_envs = cfg.num_envs if num_envs is None else num_envs
        self.device = resolve_device(device)
        torch.manual_seed(cfg.seed)

        self.mj_model = compile_scene(cfg.scene)
        cfg.sim.decimation = max(1, cfg.sim.decimation)
        self.sim = Simulator(self.mj_model, num_envs, self.device, self._sim_cfg())
        # One reduction of the contact buffer per step serves the sensors and the objects.
        self.contact_forces = attach_reducer(
            self.sim, scene_contact_slots(self.mj_model, cfg.scene))
        self.scene = Scene(self.sim, self.contact_forces, cfg.scene)
        """The entities: ``scene.robot``, ``scene["<object>"]``, ``scene.contacts``,
        ``scene.sensors["<sensor>"]``."""
        self.robot: RobotView = self.scene.robot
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

        self.step_cache = StepCache()
        """What several terms of a step read, built once (``managers/step_cache.py``)."""
        self.load_managers()
        self.reward_manager.void = self.sim.diverged  # diverged worlds earn nothing

        self._log_keys: list[str] = []
        self._log_sums = torch.zeros(0, device=dev)
        self._log_last = torch.zeros(0, device=dev)
        self._log_count = torch.zeros((), device=dev)
        self._steps_in_log_window = 0
        self._diverged_in_window = torch.zeros((), device=dev)

        self._constants: dict[Hashable, Any] = {}
        self._actions_in = torch.zeros(num_envs, self.num_actions, device=dev)
        self._rewards = torch.zeros(num_envs, device=dev)
        self._dones = torch.zeros(num_envs, dtype=torch.bool, device=dev)
        self._time_outs = torch.zeros(num_envs, dtype=torch.bool, device=dev)
        self._use_step_graph = self.device.startswith("cuda") and cfg.capture_step_graph
        self._step_graph: torch.cuda.CUDAGraph | None = None
        self._eager_steps_before_capture = 3
        self._step_graph_epoch = -1
        self.capture_failure: str | None = None
        """Why the step-graph capture failed (the env then steps eagerly), else None."""
        self.obs_buf: TensorDict | None = None
        self._before_reset_hooks: list[Callable[[torch.Tensor], None]] = []

        check_term_shapes(self)
        self.event_manager.apply("startup")
        everyone = torch.ones(num_envs, dtype=torch.bool, device=dev)
        self._reset(everyone, log=False)
        self._write_observations()

    def load_managers(self) -> None:
        """Build the managers from ``cfg.managers`` in dependency order (actions first:
        their size is the policy's output; commands before the terms that read them).
        Subclasses override this to add or replace managers."""
        classes = self.cfg.managers
        self.action_manager: ActionManager = classes.actions(self.cfg.actions, self)
        self.num_actions = self.action_manager.total_dim
        self.command_manager: CommandManager = classes.commands(self.cfg.commands, self)
        self.termination_manager: TerminationManager = classes.terminations(
            self._termination_terms(), self)
        self.reward_manager: RewardManager = classes.rewards(self.cfg.rewards, self)
        self.event_manager: EventManager = classes.events(self.cfg.events, self)
        self.observation_manager: ObservationManager = classes.observations(
            self.cfg.observations, self)

    # ----------------------------------------------------------------- helpers
    def _sim_cfg(self) -> SimCfg:
        """``cfg.sim`` with the model fields the events declare kept per world."""
        declared = event_model_fields(self.cfg.events, self.mj_model)
        fields = (*self.cfg.sim.per_world_fields,
                  *(f for f in declared if f not in self.cfg.sim.per_world_fields))
        return dataclasses.replace(self.cfg.sim, per_world_fields=fields)

    def constant(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """A device constant built once (terms use it for index tensors, so the step does
        no host-to-device copies and can be captured in a CUDA graph)."""
        value = self._constants.get(key)
        if value is None:
            value = self._constants[key] = build()
        return value

    def _termination_terms(self) -> dict[str, TerminationTermCfg]:
        """The task's terminations plus ``diverged`` while the divergence guard is on: a
        world the guard caught must restart even where a tool dropped the failure terms
        (``cm-play --no-terminations``)."""
        terms = dict(self.cfg.terminations)
        if self.sim.divergence_guard is not None and "diverged" not in terms:
            from contactmimic.mdp.terminations import diverged

            terms["diverged"] = TerminationTermCfg(func=diverged)
        return terms

    # ----------------------------------------------------------------- VecEnv
    @property
    def observations(self) -> TensorDict:
        """The observation buffer (written by the constructor's first reset)."""
        if self.obs_buf is None:
            raise RuntimeError("observations read before the env wrote its first ones")
        return self.obs_buf

    def get_observations(self) -> TensorDict:
        return self.observations

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        self._actions_in.copy_(actions)
        if self._use_step_graph:
            self._graph_step()
        else:
            self._step_core()
        self.common_step_counter += 1
        self.sim.after_step()
        # Outputs are copies: rsl-rl keeps references across steps, the buffers are reused.
        extras: dict[str, Any] = {"time_outs": self._time_outs.clone()}
        self._steps_in_log_window += 1
        if self._steps_in_log_window >= self.cfg.log_interval_steps:
            extras["log"] = self._flush_logs()
        return self.observations.clone(), self._rewards.clone(), self._dones.clone(), extras

    def _step_core(self) -> None:
        """All device work of one step, writing into persistent buffers only."""
        self.action_manager.process(self._actions_in)
        self.action_manager.apply()
        self.sim.physics_step()  # ends with a kinematics pass: body poses are current
        self.episode_length_buf += 1
        with self.step_cache.window():  # until the commands advance, terms only read
            self.command_manager.refresh_state()
            self._dones.copy_(self.termination_manager.compute())
            diverged = self.sim.diverged
            self._rewards.copy_(self.reward_manager.compute(self.step_dt))
            self._rewards.masked_fill_(diverged, 0.0)  # also what a subclass added on top
            self._diverged_in_window += diverged.sum()
            self._time_outs.copy_(self.termination_manager.time_outs)
            for hook in self._before_reset_hooks:  # none in training
                hook(self._dones)
        self.command_manager.compute(self.step_dt)
        if self.num_envs == 1 and self.sim.host_physics is not None and not bool(
                self._dones.any()):
            # one world on the host (a live viewer): it did not end, so the masked reset
            # would change nothing; the commands still re-express the advanced reference.
            # (With more worlds the reset runs every step, as on mujoco-warp: the random
            # draws of the other worlds must not depend on whether one ended.)
            self.command_manager.post_reset()
        else:
            self._reset(self._dones)
        self.event_manager.apply("interval", dt=self.step_dt)
        self._write_observations()

    def _write_observations(self) -> None:
        with self.step_cache.window():
            obs = self.observation_manager.compute()
        if self.obs_buf is None:
            self.obs_buf = obs.clone()
        else:
            self.obs_buf.update_(obs)

    def _graph_step(self) -> None:
        """CUDA: after a few eager steps, capture the whole step (torch terms and the
        mujoco-warp substeps) in one CUDA graph and replay it. A capture that fails leaves
        the env on the eager step, with one warning naming the reason."""
        if self._step_graph is not None and self._step_graph_epoch != self.sim.graph_epoch:
            # the physics step changed since the capture (a hook or contact forces added)
            self._step_graph, self._eager_steps_before_capture = None, 1
        if self._step_graph is None:
            if self._eager_steps_before_capture > 0:
                self._eager_steps_before_capture -= 1
                self._step_core()
                return
            rng = torch.cuda.get_rng_state(self.device)
            try:
                self._step_graph = self._capture_step()
            except Exception as exc:
                self._abandon_capture(exc, rng)
                self._step_core()
                return
        self._step_graph.replay()

    def _capture_step(self) -> torch.cuda.CUDAGraph:
        """Record one whole step (the warp work on torch's capture stream) and replay it
        once: capturing only records, the replay performs this step."""
        graph = torch.cuda.CUDAGraph()
        torch.cuda.synchronize(self.device)
        with torch.cuda.graph(graph), self.sim.external_capture():
            self._step_core()
        self._step_graph_epoch = self.sim.graph_epoch
        graph.replay()
        return graph

    def _abandon_capture(self, exc: Exception, rng: torch.Tensor) -> None:
        """Back to the eager step after a failed capture (``torch.cuda.graph`` ends the
        capture on its way out): restore the CUDA RNG state taken before it, drop the warp
        graphs, and warn once."""
        import warnings

        if torch.cuda.is_current_stream_capturing():
            raise ContactMimicError(
                f"CUDA graph capture of the env step failed and could not be ended "
                f"({type(exc).__name__}); run with EnvCfg.capture_step_graph=False "
                "(cm-train --eager-step)") from exc
        torch.cuda.synchronize(self.device)
        torch.cuda.set_rng_state(rng, self.device)
        self.sim.drop_graphs()
        self._use_step_graph = False
        reason = str(exc).splitlines()[0] if str(exc) else ""
        warnings.warn(
            f"CUDA graph capture of the env step failed ({type(exc).__name__}: {reason}); "
            "running the eager step (EnvCfg.capture_step_graph=False silences this)",
            RuntimeWarning,
            stacklevel=3,
        )
        self.capture_failure = f"{type(exc).__name__}: {reason}"

    def reset(self) -> TensorDict:
        """Reset every world (rsl-rl does not need it; tools and tests do)."""
        self._reset(torch.ones(self.num_envs, dtype=torch.bool, device=self.device), log=False)
        self._write_observations()
        return self.observations.clone()

    # ------------------------------------------------------- public state access
    # For evaluation, the viewer and tools, which set worlds up by hand between steps.
    def refresh_observations(self) -> TensorDict:
        """Recompute the observations from the current state (after writing state or
        commands by hand, so the next action sees it) and return them: the env's
        observation buffer, as ``get_observations`` does."""
        self._write_observations()
        return self.observations

    def reset_worlds(self, env_mask: torch.Tensor, log: bool = True) -> None:
        """Reset the worlds in ``env_mask`` (bool, one per world) as a step does when they
        terminate; ``log`` adds their episodes to the logged statistics. The observations
        are not recomputed: call ``refresh_observations`` before the next action."""
        self._reset(env_mask, log=log)

    def add_before_reset_hook(self, hook: Callable[[torch.Tensor], None]
                              ) -> Callable[[], None]:
        """Call ``hook(dones)`` in every step after the terminations and rewards and before
        the commands advance and the ended worlds are reset: the state it sees is the one
        the step's rewards scored, the last state of the episodes that end in this step
        (the state ``step`` leaves for them is their next episode's first). It must only
        read, and write into buffers it owns (on CUDA it is part of the captured step
        graph, replayed every step). Returns the function that removes it. Training adds
        none: the observations and rewards do not change."""
        self._before_reset_hooks.append(hook)
        self._drop_step_graph()

        def remove() -> None:
            if hook in self._before_reset_hooks:
                self._before_reset_hooks.remove(hook)
                self._drop_step_graph()

        return remove

    def _drop_step_graph(self) -> None:
        """Forget a captured step graph (the step changed): the next step runs eagerly and
        the one after captures the new step."""
        if self._step_graph is not None:
            self._step_graph, self._eager_steps_before_capture = None, 1

    @property
    def step_graph_active(self) -> bool:
        """Whether steps replay a captured CUDA graph (False while eager or after a failed
        capture, see ``capture_failure``)."""
        return self._use_step_graph and self._step_graph is not None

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
        self.refresh_after_state_write(env_mask)
        self.episode_length_buf.masked_fill_(env_mask, 0)
        if log:
            self._accumulate_logs(logs, env_mask.float())

    def refresh_after_state_write(self, env_mask: torch.Tensor) -> None:
        """After qpos/qvel of the worlds in ``env_mask`` were overwritten: forget their solver
        warm start, recompute kinematics and let the commands re-express their references."""
        self.sim.clear_warmstart(env_mask)
        self.sim.forward_kinematics()
        self.command_manager.post_reset()

    def _accumulate_logs(self, logs: dict[str, torch.Tensor], w: torch.Tensor) -> None:
        """Add the ended episodes' values (per world, weighted by the reset mask) to the
        window sums: one stacked matrix-vector product, on device."""
        if list(logs) != self._log_keys:
            # Normal tensors even when the first reset happens under torch.inference_mode
            # (rsl-rl's rollouts): a later step outside it must be able to add to them.
            with torch.inference_mode(False):
                self._log_keys = list(logs)
                self._log_sums = torch.zeros(len(logs), device=self.device)
                self._log_last = torch.zeros(len(logs), device=self.device)
        values = torch.stack([v.float().expand(self.num_envs) for v in logs.values()])
        self._log_sums.add_(values @ w)
        self._log_count.add_(w.sum())

    def _flush_logs(self) -> dict[str, torch.Tensor]:
        """Means over the episodes that ended in the window; where none ended, the last
        window's values are repeated (kept on device: no host sync)."""
        mean = self._log_sums / self._log_count.clamp(min=1.0)
        self._log_last = torch.where(self._log_count > 0, mean, self._log_last)
        self._log_sums.zero_()
        self._log_count.zero_()
        logs = {k: self._log_last[i] for i, k in enumerate(self._log_keys)}
        logs.update(self.command_manager.window_logs())
        logs["Faults/diverged"] = self._diverged_in_window.clone()
        self._warn_if_diverging(self._steps_in_log_window)
        self._diverged_in_window.zero_()
        self._steps_in_log_window = 0
        return logs

    def _warn_if_diverging(self, steps: int) -> None:
        """One line when the window's share of diverged world-steps passes the configured
        rate (one host read per rollout, like the overflow check)."""
        guard = self.sim.divergence_guard
        if guard is None or steps == 0:
            return
        count = int(self._diverged_in_window.item())
        rate = count / (steps * self.num_envs)
        if rate > guard.cfg.warn_rate:
            print(f"warning: {count} of {steps * self.num_envs} world-steps diverged in the "
                  f"last {steps} steps ({rate:.2%} > SimCfg.divergence.warn_rate "
                  f"{guard.cfg.warn_rate:.2%}); those worlds were reset, but check the "
                  "randomisation ranges and the actuator gains", file=sys.stderr, flush=True)

    def close(self) -> None:
        pass
