"""A trajectory set ends as soon as every episode has: the steps after count for no episode,
so stopping there changes no reported number (cm-eval used to run every set for the whole
clip after every world had failed)."""

from __future__ import annotations

import math
from typing import Any

import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.eval.metrics import summarize
from contactmimic.eval.rollout import run_set, set_steps
from contactmimic.registry import get_task
from contactmimic.rl.policy_loader import PlaySettings, env_cfg_for_run


def flailing(env: ManagerBasedRLEnv) -> Any:
    """A deterministic policy that throws the robot over within a second."""
    pattern = torch.where(torch.arange(env.num_actions) % 2 == 0, 4.0, -4.0)

    def policy(obs: Any) -> torch.Tensor:
        return pattern.expand(env.num_envs, -1).clone()

    return policy


def test_a_set_stops_when_every_episode_ended_with_the_same_numbers() -> None:
    spec = get_task("Sit-And-Squat")
    cfg = env_cfg_for_run(spec, {}, PlaySettings(num_envs=2, obs_noise=False))
    env = ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")
    cmd = env.command_manager.get_term("motion")
    steps = set_steps(cmd, 200)
    # (the same random stream for both: the step an episode ends in records the world after
    # the env's reset, drawn at random)
    torch.manual_seed(0)
    stopped = run_set(env, flailing(env), "near_on", "left_hip_pitch_joint", max_steps=steps)
    torch.manual_seed(0)
    full = run_set(env, flailing(env), "near_on", "left_hip_pitch_joint", max_steps=steps,
                   stop_when_all_ended=False)
    assert stopped.failed.all(), "the flailing policy should fail every episode"
    assert len(full.alive) == steps
    assert len(stopped.alive) < steps // 2, f"ran {len(stopped.alive)} of {steps} steps"
    assert not full.alive[len(stopped.alive):].any()
    a, b = summarize(stopped), summarize(full)
    assert a.keys() == b.keys()
    for metric in a:
        for stat in ("mean", "std"):
            x, y = a[metric][stat], b[metric][stat]
            assert (math.isnan(x) and math.isnan(y)) or x == y, (metric, stat, x, y)
    env.close()
