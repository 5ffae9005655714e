"""The step cache (``managers/step_cache.py``): values shared inside a window only, and no
value of one window read in another (the robot moves, the commands advance and worlds reset
between the step's two windows)."""

from __future__ import annotations

import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.managers.step_cache import StepCache, shared
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand


def test_values_are_shared_inside_a_window_and_built_afresh_outside() -> None:
    cache = StepCache()
    builds: list[int] = []

    def build() -> int:
        builds.append(1)
        return len(builds)

    assert cache.get("k", build) == 1 and cache.get("k", build) == 2  # no window: each read
    with cache.window():
        assert cache.get("k", build) == 3 and cache.get("k", build) == 3
        with cache.window():  # nested: part of the open window
            assert cache.get("k", build) == 3
        assert cache.is_open and cache.get("k", build) == 3
    assert not cache.is_open
    with cache.window():  # a new window starts empty
        assert cache.get("k", build) == 4


def test_shared_without_a_cache_builds_every_time() -> None:
    class Owner:
        env = None

    assert shared(Owner(), "k", lambda: 1) == 1


def test_no_stale_read_across_windows_or_outside_them(tracking_env: ManagerBasedRLEnv) -> None:
    """The observations a step writes equal the ones computed afresh after it (outside any
    window: every value rebuilt); a value cached in the step's first window (before the
    commands advance) would differ. Outside a window a read follows a hand-written state."""
    env = tracking_env
    env.reset()
    cmd = env.command_manager.get_term("motion")
    assert isinstance(cmd, MotionCommand)
    for _ in range(3):
        obs = env.step(torch.zeros(env.num_envs, env.num_actions))[0]
        fresh = env.observation_manager.compute_group("critic")  # the critic has no noise
        assert torch.equal(obs["critic"], fresh)
    before = cmd.anchor_pos_w.clone()
    saved = cmd.time_steps.clone()
    cmd.time_steps.copy_((saved + cmd.num_frames // 2) % (cmd.num_frames - 1))
    cmd.refresh_frame()
    try:
        moved = cmd.anchor_pos_w
        assert torch.equal(moved, cmd.ref_anchor_pos_all[cmd.frame])
        assert not torch.equal(moved, before)
        with env.step_cache.window():  # inside a window the first read is kept
            first = cmd.anchor_pos_w
            assert cmd.anchor_pos_w is first
    finally:
        cmd.time_steps.copy_(saved)
        cmd.refresh_frame()
    assert not env.step_cache.is_open
    assert torch.equal(cmd.anchor_pos_w, before)
