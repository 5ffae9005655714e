"""Every registered task trains for 2 PPO iterations on CPU (few worlds, real simulator): the
iterations run, every loss of every update is finite and the update moves the policy's
parameters (an update that changes nothing, or a loss that never reaches the actor, fails)."""

from __future__ import annotations

import math

import pytest
import torch
from rsl_rl.runners import OnPolicyRunner

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task, list_tasks

CLIP_OPTIONS = {"clip", "clips"}
ALL_TASKS = [t.name for t in list_tasks() if not CLIP_OPTIONS & set(t.options)]
"""The tasks that build without a clip option (Contact-Clip: tests/test_contact_clip.py)."""
TASKS = [t for t in ALL_TASKS if not t.endswith("-Onboard") or t == "Sit-And-Squat-Onboard"]
"""The tasks trained here: the onboard variants differ from their motion's task by the actor's
terms only, the same for every motion, so one of them trains (tests/test_onboard.py)."""


def test_forty_four_contact_tasks_are_registered() -> None:
    contact = [t for t in ALL_TASKS if t not in ("Track-Stand-Squat", "Chair-Motions")]
    assert len(contact) == 44  # the paper's ten motions and Pick-Box-From-Table, 4 ids each
    assert "Chair-Motions" in ALL_TASKS  # one multi-motion task over three of them
    assert {t.name for t in list_tasks() if CLIP_OPTIONS & set(t.options)} == {
        "Contact-Clip", "Contact-Clip-Keypoint-Only", "Contact-Clip-No-Aug",
        "Contact-Clip-Onboard", "Contact-Multi"}
    # --mode: every contact motion task with the contact rewards (not the keypoint-only one)
    assert {t for t in contact if "mode" in get_task(t).options} == {
        t for t in contact if not t.endswith("-Keypoint-Only")}
    for suffix in ("-Keypoint-Only", "-No-Aug", "-Onboard"):
        assert sum(t.endswith(suffix) for t in contact) == 11


@pytest.mark.parametrize("task", TASKS)
def test_task_trains_two_iterations(task: str) -> None:
    spec = get_task(task)
    env_cfg = spec.env_cfg()
    runner_cfg = spec.runner_cfg()
    runner_cfg.num_steps_per_env = 8
    env_cfg.log_interval_steps = runner_cfg.num_steps_per_env
    env = ManagerBasedRLEnv(env_cfg, num_envs=2, device="cpu")
    runner = OnPolicyRunner(env, runner_cfg.to_rsl_rl(), log_dir=None, device="cpu")
    losses: list[dict[str, float]] = []
    update = runner.alg.update

    def recorded_update() -> dict[str, float]:
        losses.append(update())
        return losses[-1]

    runner.alg.update = recorded_update  # type: ignore[method-assign]  # records each loss
    policy = runner.alg.get_policy()
    before = {k: v.detach().clone() for k, v in policy.state_dict().items()}
    runner.learn(num_learning_iterations=2)
    assert runner.current_learning_iteration == 1
    obs = env.get_observations()
    assert all(torch.isfinite(v).all() for v in obs.values())
    assert len(losses) == 2 and all(math.isfinite(v) for loss in losses for v in loss.values())
    assert {"surrogate", "value"} <= losses[0].keys(), losses[0]
    after = dict(policy.state_dict())
    assert all(torch.isfinite(v).all() for v in after.values())
    moved = [k for k, v in before.items()
             if v.is_floating_point() and not torch.equal(v, after[k])]
    weights = [k for k, v in before.items() if v.is_floating_point() and v.dim() == 2]
    assert set(weights) <= set(moved), f"the update left {sorted(set(weights) - set(moved))}"
