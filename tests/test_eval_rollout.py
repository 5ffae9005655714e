"""Trajectory sets (``eval/rollout.py``): a set ends as soon as every episode has (the steps
after count for no episode, so stopping there changes no reported number); every set runs
episodes of its own, also two sets of the same keypoints and label; and the step in which
an episode ends records that episode's last state, not the first of the next one."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.eval.metrics import summarize
from contactmimic.eval.rollout import SETS, run_set, seed_of_set, set_spec, set_steps


def flailing(env: ManagerBasedRLEnv) -> Any:
    """A deterministic policy that throws the robot over within a second."""
    pattern = torch.where(torch.arange(env.num_actions) % 2 == 0, 4.0, -4.0)

    def policy(obs: Any) -> torch.Tensor:
        return pattern.expand(env.num_envs, -1).clone()

    return policy


def test_a_set_stops_when_every_episode_ended_with_the_same_numbers(
        sit_eval_env: ManagerBasedRLEnv) -> None:
    env = sit_eval_env
    cmd = env.command_manager.get_term("motion")
    steps = set_steps(cmd, 200)
    # (the same random stream for both: the two rollouts agree step for step)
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


def still(env: ManagerBasedRLEnv) -> Any:
    """A deterministic policy holding the default pose."""
    def policy(obs: Any) -> torch.Tensor:
        return torch.zeros(env.num_envs, env.num_actions)

    return policy


def test_sets_that_share_keypoints_run_episodes_of_their_own(
        sit_eval_env: ManagerBasedRLEnv) -> None:
    """Sit-And-Squat's far + on follows near + on's keypoints with its label: the same
    command, but drawn from its own seed stream it is other episodes (other masses and
    frictions), and the same ones again from the same seed."""
    env = sit_eval_env
    cmd = env.command_manager.get_term("motion")
    assert set_spec(cmd, "far_on") == set_spec(cmd, "near_on")
    assert len({seed_of_set(0, s) for s in SETS} | {seed_of_set(1, s) for s in SETS}) == 8
    steps, joint = 12, "left_hip_pitch_joint"
    near = run_set(env, still(env), "near_on", joint, steps, seed=seed_of_set(0, "near_on"))
    far = run_set(env, still(env), "far_on", joint, steps, seed=seed_of_set(0, "far_on"))
    again = run_set(env, still(env), "far_on", joint, steps, seed=seed_of_set(0, "far_on"))
    assert np.array_equal(far.body_pos, again.body_pos)
    assert np.array_equal(far.key_torque, again.key_torque)
    gap = np.abs(far.body_pos - near.body_pos).max()
    assert gap > 1e-4, f"far + on repeats near + on's episodes (largest difference {gap})"
    assert not np.array_equal(far.key_torque, near.key_torque)


def test_the_step_an_episode_ends_in_records_its_own_last_state(
        sit_eval_env: ManagerBasedRLEnv) -> None:
    """World 0's episode is made to time out in step ``end`` (its episode counter set to
    the limit before that step); what that step records for it is what the same rollout
    records at ``end`` when the episode goes on, not the state the env's auto-reset wrote
    (a start drawn at random from the training distribution)."""
    env, end, joint = sit_eval_env, 5, "left_hip_pitch_joint"
    seed = seed_of_set(0, "near_on")
    cmd = env.command_manager.get_term("motion")
    after_reset: list[np.ndarray] = []

    def end_world_0(env_: Any, obs: Any, alive: torch.Tensor) -> None:
        step = int(env_.episode_length_buf[1])  # world 1 runs on: its count is the step
        if step == end:
            env_.episode_length_buf[0] = env_.max_episode_length - 1
        if step == end + 1:  # what the env left after step ``end``: the reset's state
            after_reset.append(cmd.robot_body_pos_w[0].cpu().numpy())

    going_on = run_set(env, still(env), "near_on", joint, end + 2, seed=seed)
    ended = run_set(env, still(env), "near_on", joint, end + 2, seed=seed,
                    on_step=end_world_0)
    assert ended.alive[end, 0] and not ended.alive[end + 1, 0], "world 0 ends in step end"
    assert not ended.failed[0]  # a time-out
    for field in ("body_pos", "ref_body_pos", "force", "key_torque"):
        a, b = getattr(ended, field), getattr(going_on, field)
        assert np.array_equal(a[: end + 1], b[: end + 1]), field
    # the state the step left (the reset's) is another one: the test can tell them apart
    assert np.abs(after_reset[0] - ended.body_pos[end, 0]).max() > 1e-3
